"""The simulator on wall time, for protocol emulators: the physics and the camera behind a
fake drone that speaks a real network protocol.

`RealTimeSim` wraps a `Simulation` and steps it on its own thread at the camera frame rate
against the wall clock. A protocol emulator (tests/emulators/tello.py, ardrone.py) owns the
sockets and translates between bytes and this class:

    sim = Simulation(scene, profile, seed=1, noise="none")
    physics = RealTimeSim(sim, command_timeout_s=15.0)      # no thread yet
    physics.add_listener(send_navdata_and_video)            # runs on the physics thread
    physics.start()
    ...  # socket thread, for every packet that arrives:
    physics.note("command", raw)          # recorded, resets the link watchdog
    physics.takeoff(raw) / physics.land(raw) / physics.move(VelocityCommand(...), raw)
    physics.when(lambda s: s.state is FlightState.FLYING, reply_ok)   # one-shot
    ...
    physics.stop()

Inputs (`takeoff`, `land`, `move`, `set_battery`) may come from any thread: they are queued
and applied at the start of the next step, so the simulation is only ever touched by the
physics thread. The latest `move` is held and re-applied every step, as a drone holds its
last stick command. Every input is kept in `commands` (so a test can assert that a land
arrived) with the wall and simulated time it arrived.

After each step every listener gets a `Snapshot`: the frame the simulated camera produced
this step (video delay and noise of the sim's noise level applied; None when the sim dropped
it), the sim's navdata, ground truth, battery and motor time. `go_silent()` stops calling
listeners (so an emulator sends no navdata and no video) while inputs are still accepted;
`resume()` undoes it. One-shot `when` callbacks still fire while silent: the emulator decides
whether a silent drone answers.

The optional watchdog (`command_timeout_s`) models firmware that gives up on a silent
controller: when no input has arrived for that long while flying (counted from the end
of the take-off, as the Tello counts from the end of the command it executed), it lands (the Tello's
15 s rule) or hovers (`timeout_action="hover"`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from control.command import VelocityCommand
from robots.interfaces import FlightState, NavData
from robots.sim.simulator import GroundTruth, Simulation

log = logging.getLogger(__name__)

TIMEOUT_ACTIONS = ("land", "hover")


@dataclass(frozen=True)
class Snapshot:
    """The simulated drone after one step."""

    seq: int                      # steps since start
    wall_ns: int                  # time.monotonic_ns() when the step finished
    sim_ns: int                   # the simulation's clock
    state: FlightState
    frame: np.ndarray | None      # BGR, the sim profile's camera size (read-only)
    navdata: NavData              # as the simulated drone reports it (noise applied)
    truth: GroundTruth            # where it really is
    battery_pct: float
    motor_time_s: float           # seconds airborne since start (motors spinning)
    command: VelocityCommand      # the held command applied this step


_Watch = tuple[Callable[[Snapshot], bool], Callable[[Snapshot], None]]


@dataclass(frozen=True)
class ReceivedCommand:
    """One input as it arrived: kind is the emulator's name for it ("takeoff", "land",
    "move", or a protocol word such as "command", "streamon", "malformed")."""

    wall_ns: int
    sim_ns: int
    kind: str
    raw: bytes | str | None


class RealTimeSim:
    """Steps a `Simulation` at its frame rate on wall time, on a thread of its own."""

    def __init__(self, sim: Simulation, *, speed: float = 1.0, command_timeout_s: float | None = None,
                 timeout_action: str = "land", name: str = "emulator-physics") -> None:
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        if timeout_action not in TIMEOUT_ACTIONS:
            raise ValueError(f"timeout_action must be one of {TIMEOUT_ACTIONS}, got {timeout_action!r}")
        self.sim = sim
        self.frame_rate = sim.profile.camera.frame_rate
        self.period_ns = int(1e9 / (self.frame_rate * speed))
        self.command_timeout_s = command_timeout_s
        self.timeout_action = timeout_action
        self.name = name
        self.overruns = 0               # steps that started more than a period late
        self.listener_errors = 0
        self.watchdog_fired = 0
        self._lock = threading.Lock()
        # (kind, action, one-shot watch registered once the action is applied)
        self._pending: list[tuple[str, Callable[[], None], _Watch | None]] = []
        self._held = VelocityCommand.hover()
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._once: list[_Watch] = []
        self._commands: list[ReceivedCommand] = []
        self._latest: Snapshot | None = None
        self._step_done = threading.Condition(self._lock)
        self._silent = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._motor_time_s = 0.0
        self._last_input_sim_ns = 0
        self._was_state = FlightState.LANDED
        self._seq = 0

    # Lifecycle ---------------------------------------------------------------------------
    def start(self) -> "RealTimeSim":
        if self._thread is not None:
            raise RuntimeError("RealTimeSim already started")
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop stepping; safe to call twice."""
        self._stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def __enter__(self) -> "RealTimeSim":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # Inputs (any thread) -----------------------------------------------------------------
    def note(self, kind: str, raw: bytes | str | None = None) -> None:
        """Record an input that has no physical effect (and reset the watchdog)."""
        with self._lock:
            self._record(kind, raw)

    def takeoff(self, raw: bytes | str | None = None,
                on_done: Callable[[Snapshot, bool], None] | None = None) -> bool:
        """Queue a take-off; False (recorded, not applied) unless the drone is landed now.

        on_done(snapshot, ok) runs on the physics thread when the climb ends: ok True when
        flying, False when a landing cut it short (as the Tello answers `takeoff`)."""
        def finished(s: Snapshot) -> bool:
            return s.state in (FlightState.FLYING, FlightState.LANDING, FlightState.LANDED)
        watch = None if on_done is None else (finished, lambda s: on_done(s, s.state == FlightState.FLYING))
        with self._lock:
            self._record("takeoff", raw)
            if self._state_now() != FlightState.LANDED:
                return False
            self._pending.append(("takeoff", self.sim.drone.takeoff, watch))
            return True

    def land(self, raw: bytes | str | None = None,
             on_done: Callable[[Snapshot, bool], None] | None = None) -> bool:
        """Queue a landing; False (recorded, not applied) unless the drone is airborne now.
        on_done(snapshot, True) runs on the physics thread once it is down."""
        watch = None if on_done is None else (lambda s: s.state == FlightState.LANDED,
                                              lambda s: on_done(s, True))
        with self._lock:
            self._record("land", raw)
            if self._state_now() not in (FlightState.FLYING, FlightState.TAKING_OFF):
                return False
            self._pending.append(("land", self.sim.drone.land, watch))
            return True

    def move(self, command: VelocityCommand, raw: bytes | str | None = None) -> None:
        """Hold this normalised command from the next step on."""
        with self._lock:
            self._record("move", raw)
            self._held = command

    def set_battery(self, pct: float) -> None:
        """Test hook: set the simulated battery level (the firmware lands at 0 %)."""
        def apply() -> None:
            self.sim.drone.battery_pct = float(pct)
        with self._lock:
            self._pending.append(("battery", apply, None))

    # Outputs -----------------------------------------------------------------------------
    def add_listener(self, listener: Callable[[Snapshot], None]) -> None:
        """Call `listener(snapshot)` on the physics thread after every step (unless silent)."""
        with self._lock:
            self._listeners.append(listener)

    def when(self, predicate: Callable[[Snapshot], bool], callback: Callable[[Snapshot], None]) -> None:
        """Call `callback(snapshot)` once, after the first step whose snapshot satisfies
        `predicate` (checked after every step from now on, possibly the one in progress,
        silent or not). To watch the effect of an input, use takeoff/land's `on_done`."""
        with self._lock:
            self._once.append((predicate, callback))

    def latest(self) -> Snapshot | None:
        with self._lock:
            return self._latest

    def wait_until(self, predicate: Callable[[Snapshot], bool], timeout_s: float) -> Snapshot | None:
        """Block until a step's snapshot satisfies `predicate`; None on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                if self._latest is not None and predicate(self._latest):
                    return self._latest
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._stop.is_set():
                    return None
                self._step_done.wait(min(remaining, 0.1))

    def hold(self, send: Callable[[], None], seconds: float, *, rate_hz: float = 30.0,
             wall_limit: float = 20.0) -> tuple[Snapshot, Snapshot]:
        """Call `send` at `rate_hz` (as the runner sends commands) for `seconds` of simulated
        time; returns the snapshots where the hold began and ended. Simulated, not wall,
        seconds: a loaded machine steps the physics slower than the wall clock, which would
        shorten the manoeuvre. TimeoutError after `wall_limit` times `seconds` of wall time."""
        first = self.wait_until(lambda s: True, 5.0)
        if first is None:
            raise TimeoutError("the emulator's physics has not stepped yet")
        held_ns = int(seconds * 1e9)
        deadline = time.monotonic() + wall_limit * seconds
        while True:
            latest = self.latest()
            if latest.sim_ns - first.sim_ns >= held_ns:
                return first, latest
            if time.monotonic() > deadline:
                raise TimeoutError(f"the emulator stepped {(latest.sim_ns - first.sim_ns) / 1e9:.2f} s of "
                                   f"{seconds} s in {wall_limit * seconds:.0f} s of wall time")
            send()
            time.sleep(1 / rate_hz)

    # Test hooks ----------------------------------------------------------------------------
    def go_silent(self) -> None:
        """Stop all outgoing navdata and video; inputs are still accepted and recorded."""
        self._silent.set()

    def resume(self) -> None:
        self._silent.clear()

    @property
    def silent(self) -> bool:
        return self._silent.is_set()

    @property
    def commands(self) -> list[ReceivedCommand]:
        """Every input received so far, oldest first (a copy)."""
        with self._lock:
            return list(self._commands)

    def commands_of(self, kind: str) -> list[ReceivedCommand]:
        return [c for c in self.commands if c.kind == kind]

    def wait_for_command(self, kind: str, timeout_s: float) -> ReceivedCommand | None:
        """The first input of `kind`, waiting up to `timeout_s` for it to arrive."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = self.commands_of(kind)
            if found:
                return found[0]
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)

    # The physics thread ------------------------------------------------------------------
    def _record(self, kind: str, raw: bytes | str | None) -> None:
        # Called with the lock held.
        self._commands.append(ReceivedCommand(time.monotonic_ns(), self.sim.now_ns, kind, raw))
        self._last_input_sim_ns = self.sim.now_ns

    def _state_now(self) -> FlightState:
        # The state after the actions already queued: a takeoff queued but not yet applied
        # counts as taking off, so a second one is refused.
        kinds = [kind for kind, _, _ in self._pending]
        if "takeoff" in kinds:
            return FlightState.TAKING_OFF
        if "land" in kinds:
            return FlightState.LANDING
        return self._latest.state if self._latest is not None else self.sim.drone.state

    def _run(self) -> None:
        next_ns = time.monotonic_ns()
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if now < next_ns:
                time.sleep((next_ns - now) * 1e-9)
            elif now - next_ns > self.period_ns:
                # Behind by more than a frame (the machine is busy): carry on from now rather
                # than stepping in a burst, so simulated time stays close to wall time.
                self.overruns += 1
                next_ns = now
            next_ns += self.period_ns
            try:
                snapshot = self._step()
            except Exception:          # a bug in the sim must not hang the test silently
                log.exception("%s: simulation step failed; stopping", self.name)
                self._stop.set()
                break
            self._notify(snapshot)
        with self._lock:
            self._step_done.notify_all()

    def _step(self) -> Snapshot:
        sim = self.sim
        drone = sim.drone
        with self._lock:
            pending, self._pending = self._pending, []
            command = self._held
        for _, action, watch in pending:
            action()
            if watch is not None:
                # Watched from this step's snapshot on, which is the first after the action.
                with self._lock:
                    self._once.append(watch)
        self._watchdog(drone)
        airborne = drone.state != FlightState.LANDED
        if drone.state == FlightState.LANDED:
            self._held_reset_if_landed()
            command = VelocityCommand.hover()
        drone.send(command)
        before = sim.now_ns
        sim.step()
        if airborne:
            self._motor_time_s += (sim.now_ns - before) * 1e-9
        observation = drone.read()
        snapshot = Snapshot(seq=self._seq, wall_ns=time.monotonic_ns(), sim_ns=sim.now_ns,
                            state=drone.state, frame=observation.frame, navdata=observation.navdata,
                            truth=sim.truth(), battery_pct=drone.battery_pct,
                            motor_time_s=self._motor_time_s, command=command)
        self._seq += 1
        with self._lock:
            self._latest = snapshot
            self._step_done.notify_all()
        return snapshot

    def _held_reset_if_landed(self) -> None:
        # A landed drone forgets its sticks: after the next take-off it hovers until told.
        with self._lock:
            self._held = VelocityCommand.hover()

    def _watchdog(self, drone) -> None:
        # The firmware counts from the end of the command it executes: not during the
        # take-off climb, and afresh once it is flying.
        was, self._was_state = self._was_state, drone.state
        if self.command_timeout_s is None or drone.state != FlightState.FLYING:
            return
        with self._lock:
            if was != FlightState.FLYING:
                self._last_input_sim_ns = self.sim.now_ns
            quiet_s = (self.sim.now_ns - self._last_input_sim_ns) * 1e-9
        if quiet_s < self.command_timeout_s:
            return
        self.watchdog_fired += 1
        log.info("%s: no command for %.1f s: %s", self.name, quiet_s, self.timeout_action)
        with self._lock:
            self._held = VelocityCommand.hover()
            self._last_input_sim_ns = self.sim.now_ns
        if self.timeout_action == "land":
            drone.land()

    def _notify(self, snapshot: Snapshot) -> None:
        with self._lock:
            listeners = [] if self._silent.is_set() else list(self._listeners)
            due = [(p, c) for p, c in self._once if self._safe(p, snapshot)]
            self._once = [entry for entry in self._once if entry not in due]
        for _, callback in due:
            self._call(callback, snapshot)
        for listener in listeners:
            self._call(listener, snapshot)

    def _safe(self, predicate: Callable[[Snapshot], bool], snapshot: Snapshot) -> bool:
        try:
            return bool(predicate(snapshot))
        except Exception:
            self.listener_errors += 1
            log.exception("%s: a `when` predicate failed", self.name)
            return False

    def _call(self, callback: Callable[[Snapshot], None], snapshot: Snapshot) -> None:
        try:
            callback(snapshot)
        except Exception:
            # An emulator bug must show up in the test log, not kill the physics thread.
            self.listener_errors += 1
            log.exception("%s: listener failed", self.name)
