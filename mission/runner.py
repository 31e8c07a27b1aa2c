"""The tick loop: read the robots, tick the tree, send exactly one command, advance the
clock; stop at SUCCESS, FAILURE or the mission time limit; always end with the drone
landed (or told to land) and return what happened.

Data flow of one tick (ARCHITECTURE.md): drone.read() and cobot.read() go to the blackboard,
the tree ticks, the one command of the tick (or hover) is sent, observers (the recorder)
see the whole tick, then the backend advances its clock."""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import PortError, reset_blackboard, set_entry
from behaviours.context import (BATTERY_LOW_KEY, COBOT_STATUS_KEY, COMMAND_KEY, OBSERVATION_KEY, TIME_LOW_KEY,
                                MissionContext)
from behaviours.mission_leaf import MissionLeaf
from control import VelocityCommand, heading_change
from mission.bt import tick_once
from mission.coverage import CoverageWatch
from mission.groot2.view import GrootView
from mission.registry import NodeRegistry
from mission.mission_result import MissionResult, milestones_dict, visit_dict
from mission.run_errors import NodeFailure, TickOverrun, TickWatchdog, located, node_where, run_time_error
from mission.supervisor import SafetyLimits, SafetySupervisor
from perception import VisualOdometry
from robots.interfaces import CoBot, CoBotState, CoBotStatus, Drone, FlightState, LinkStatus, Observation
from robots.sim.camera import floor_footprint

LANDING_GRACE_S = 15.0     # how long the runner waits for a safety landing to finish
LIVE_BREAKPOINT_HOLD_S = 60.0   # the longest a Groot2 breakpoint may hold a real drone in a hover
# How long before the mission time limit @time_low rises: a search's way home (straight
# back on odometry at 0.23-0.35 m/s from up to ~6 m), finding and centring on the pad and
# landing, with room for one pad search (an expanding square of 8 legs).
RETURN_RESERVE_S = 60.0
# SIGINT, SIGTERM and SIGHUP end a mission the same way: between two ticks, with a landing
# and a result; a second one stops the landing's wait at once (the land is already sent).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# Wall time one tick may take before the watchdog stops it. A simulated tick takes ~5 ms and
# a hardware tick must end well inside the 33 ms frame; this is a loop that cannot end.
TICK_BUDGET_S = 2.0
# Visual odometry measures shifts: a frame pair turned by more than this (0.5 deg, 15 deg/s
# at 30 fps) is a rotation it cannot read, so that step is left out...
TURNING_RAD_PER_TICK = math.radians(0.5)
# ...when the mission told the drone to yaw within the last YAW_SETTLE_S (5 yaw time
# constants of either profile, 0.2 and 0.15 s), or the yaw moved by more than this without
# being told to (a knock, a heading jump). A smaller uncommanded change is the yaw
# estimate's noise: at 0.2 deg per sample two samples differ by over 0.5 deg one tick in
# twelve, and dropping those steps cut the odometry's path by as much.
YAW_SETTLE_S = 1.0
UNCOMMANDED_TURN_RAD_PER_TICK = math.radians(2.0)


class Backend(Protocol):
    """What the runner needs from a world: robots, a mission clock and its advance, and
    in simulation the ground truth. `live`: wall time passes even while a tick is stuck
    (the supervisor then watches from a thread); `replayed`: the robots are a log, which
    cannot fly on past its last tick."""

    live: bool
    replayed: bool
    drone: Drone
    cobot: CoBot

    def now_ns(self) -> int: ...
    def advance(self) -> None: ...
    def truth(self) -> Any: ...
    def landing(self) -> Any: ...
    def marker_position(self, name: str) -> tuple[float, float] | None: ...
    def area_at(self, x: float, y: float) -> str | None: ...
    def floor_seen(self, truth: Any, margin_m: float) -> Any: ...


class SimBackend:
    """The simulator as a runner backend (fixed-step mission clock)."""

    live = False
    replayed = False

    def __init__(self, sim) -> None:
        self.sim = sim
        self.drone = sim.drone
        self.cobot = sim.cobot

    def now_ns(self) -> int:
        return self.sim.now_ns

    def advance(self) -> None:
        self.sim.step()

    def truth(self):
        return self.sim.truth()

    def landing(self):
        return self.sim.landing

    def marker_position(self, name: str) -> tuple[float, float] | None:
        return self.sim.drone.marker_position(name)

    def area_at(self, x: float, y: float) -> str | None:
        return self.sim.world.area_at(x, y)

    def floor_seen(self, truth, margin_m: float):
        """The true floor quad where an object 2 * margin_m across is seen whole."""
        return floor_footprint(self.sim.profile.camera, truth.drone, margin_m)


@dataclass(frozen=True)
class Tick:
    """Everything one tick saw and did, for observers (the MCAP recorder)."""

    index: int
    stamp_ns: int
    observation: Observation
    cobot_status: CoBotStatus
    command: VelocityCommand
    source: str
    root: Behaviour
    context: MissionContext
    truth: Any = None
    link: LinkStatus = LinkStatus()
    phase: str = "tree"               # "landing": the runner's safety landing, the tree stopped
    landing_reason: str = ""


def _leaves(root: Behaviour) -> list[MissionLeaf]:
    """The tree's mission leaves, and those a StateChart node's states run."""
    out = []
    for node in root.iterate():
        if isinstance(node, MissionLeaf):
            out.append(node)
        for inner in getattr(node, "activity_nodes", lambda: [])():
            out.extend(_leaves(inner))
    return out


def _searches(root: Behaviour, marker: str) -> bool:
    return any(leaf.searched_marker() == marker for leaf in _leaves(root))


def failing_leaf(root: Behaviour) -> Behaviour | None:
    """The deepest node that failed on the last tick (the mission's reason)."""
    found = None
    for node in root.iterate():
        if node.status == Status.FAILURE and not node.children:
            found = node
    return found


class MissionRunner:
    def __init__(self, root: Behaviour, context: MissionContext, backend: Backend, *,
                 time_limit_s: float = 300.0, odometry: VisualOdometry | None = None,
                 observers: list[Callable[[Tick], None]] | None = None, target: str = "target",
                 safety: SafetyLimits | None = None, wire_precision: bool = True,
                 tick_budget_s: float = TICK_BUDGET_S, catch_signals: bool = False,
                 return_reserve_s: float = RETURN_RESERVE_S) -> None:
        self.root = root
        self.context = context
        self.backend = backend
        self.time_limit_ns = int(time_limit_s * 1e9)
        # @time_low rises this long before the limit: the time to fly home and land.
        self.return_reserve_ns = int(min(return_reserve_s, 0.5 * time_limit_s) * 1e9)
        self._start_ns = 0
        self.coverage = CoverageWatch(context)
        self.odometry = odometry
        # False only to replay logs recorded before commands were sent at wire precision.
        self.wire_precision = wire_precision
        self.tick_budget_s = tick_budget_s
        self._watchdog = TickWatchdog(tick_budget_s)
        self._signal: str | None = None
        # Signals are the application's: `cosearch run` sets this; a library caller (a test,
        # a sweep's worker, a pool) keeps its own handlers.
        self.catch_signals = catch_signals
        self.observers = list(observers or [])
        self.target = target
        self.tree = py_trees.trees.BehaviourTree(root)
        self.ticks = 0
        self._path = 0.0
        self._last_xy: tuple[float, float] | None = None
        self._target_truth: tuple[float, float] | None = None
        self.supervisor = SafetySupervisor(backend.drone, safety or SafetyLimits(), backend.now_ns, context.log)
        self._abort: str | None = None
        self._flew = False      # a search needs the drone in the air (a blocked CoBot never gets it there)
        self._yaw_commanded_ns: int | None = None   # the last tick a yaw was sent
        self.groot: GrootView | None = None      # what Groot2 sees (groot_view)
        self._held_since: float | None = None    # wall time a Groot2 breakpoint began to hold the tick

    def groot_view(self, registry: NodeRegistry) -> GrootView:
        """The Groot2 view of this run (made once): BT.CPP's UIDs and statuses, to which
        a .btlog and a live publisher attach. Breakpoints hold the tick through
        `hold_at_breakpoint` / `release_breakpoint`."""
        if self.groot is None:
            self.groot = GrootView(self.root, registry, self.backend.now_ns)
        return self.groot

    def hold_at_breakpoint(self, node: Behaviour) -> None:
        """A Groot2 breakpoint holds the tick at `node`: the tick watchdog stands down. In
        simulation the world waits with the tick; a real drone is hovered by the
        supervisor's watch, and a hold is cut at LIVE_BREAKPOINT_HOLD_S."""
        self._watchdog.disarm()
        self._held_since = time.monotonic()
        what = "the drone hovers" if self.backend.live else "the simulated world waits"
        self.context.log(self.backend.now_ns(), "groot2", f"breakpoint at {node.name}: the tree waits, {what}", "info")

    def release_breakpoint(self, node: Behaviour) -> None:
        held = time.monotonic() - (self._held_since or time.monotonic())
        self._held_since = None
        self._watchdog.arm()
        self.context.log(self.backend.now_ns(), "groot2", f"breakpoint at {node.name} released after {held:.1f} s", "info")

    def breakpoint_over(self) -> bool:
        """Must a held breakpoint let go: a stop signal, or a real drone held too long."""
        if self._signal is not None:
            return True
        return self.backend.live and self._held_since is not None and \
            time.monotonic() - self._held_since > LIVE_BREAKPOINT_HOLD_S

    def run(self) -> MissionResult:
        reset_blackboard()
        self.tree.setup(context=self.context, now_ns=self.backend.now_ns)
        start_ns = self._start_ns = self.backend.now_ns()
        if self.groot is not None:
            self.groot.started(start_ns)
        previous = self._catch_signals() if self.catch_signals else {}
        try:
            status, reason, wall = self._fly(start_ns)
        finally:
            # Always: a handler left behind would outlive the mission (and be inherited by
            # any process forked later, which SIGTERM then could not stop).
            self._restore_signals(previous)
        result = self._result(status, reason, start_ns, wall)
        result.stopped_by = self._signal
        return result

    def _fly(self, start_ns: int) -> tuple[str, str, float]:
        """The tick loop, then the landing: (status, reason, wall seconds)."""
        wall = time.perf_counter()
        status, reason = "aborted", "interrupted"
        stop_watch = threading.Event()
        if self.backend.live:      # live time passes even while a tick is stuck
            threading.Thread(target=self.supervisor.watch, args=(stop_watch,), name="supervisor",
                             daemon=True).start()
        self._watchdog.start()
        try:
            while True:
                try:
                    self._tick()
                except PortError as exc:     # a value only known in flight: one sentence, then land
                    self._watchdog.disarm()
                    self.root.stop(Status.INVALID)
                    status, reason = "failed", located(exc)
                    self.context.log(self.backend.now_ns(), "runner", reason, "error")
                    break
                except (NodeFailure, TickOverrun) as exc:   # a node failed or looped mid-flight
                    self._watchdog.disarm()
                    cause = exc.__cause__ if isinstance(exc, NodeFailure) and exc.__cause__ is not None else exc
                    status, reason = "failed", run_time_error(cause, self.tick_budget_s)
                    try:
                        self.root.stop(Status.INVALID)
                    except Exception:        # a node that fails again while halting: land regardless
                        pass
                    self.context.log(self.backend.now_ns(), "runner", reason, "error")
                    break
                if self._signal is not None:
                    self.root.stop(Status.INVALID)
                    status, reason = "aborted", f"stopped by {self._signal}"
                    self.context.log(self.backend.now_ns(), "runner", reason, "warning")
                    break
                if self._abort is not None:
                    self.root.stop(Status.INVALID)
                    status, reason = "aborted", f"supervisor: {self._abort}"
                    break
                if self.root.status in (Status.SUCCESS, Status.FAILURE):
                    status, reason = self._verdict()
                    break
                if self.backend.now_ns() - start_ns >= self.time_limit_ns:
                    self.root.stop(Status.INVALID)     # halt whatever runs (BT.CPP halt)
                    status, reason = "timeout", f"mission time limit of {self.time_limit_ns * 1e-9:g} s"
                    break
        except BaseException as exc:
            # Ctrl-C or a bug: land first (unlogged: the fault may be the recorder's), then
            # let it propagate.
            self._safe_landing(f"{type(exc).__name__}", observed=False)
            raise
        finally:
            self._watchdog.stop()
            stop_watch.set()
            wall = time.perf_counter() - wall
        self._safe_landing(reason)
        return status, reason, wall

    def _catch_signals(self) -> dict[int, Any]:
        """Handlers for STOP_SIGNALS that ask the loop to stop after this tick (the main
        thread only; elsewhere signals are the caller's, and a signal the caller ignores, as
        a sweep's workers ignore SIGINT, stays ignored). Returns the handlers they replace."""
        if threading.current_thread() is not threading.main_thread():
            return {}

        def stop(signum: int, _frame: Any) -> None:
            if self._signal is not None:     # the second: stop waiting, the land is sent
                raise KeyboardInterrupt(f"second {signal.Signals(signum).name}")
            self._signal = signal.Signals(signum).name

        previous = {}
        for sig in STOP_SIGNALS:
            if signal.getsignal(sig) is signal.SIG_IGN:
                continue
            try:
                previous[sig] = signal.signal(sig, stop)
            except (OSError, ValueError):    # a platform without it
                pass
        return previous

    @staticmethod
    def _restore_signals(previous: dict[int, Any]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    # One tick ----------------------------------------------------------------------------
    def _tick(self) -> None:
        backend = self.backend
        obs = backend.drone.read()
        cobot = backend.cobot.read()
        storage = py_trees.blackboard.Blackboard
        set_entry(OBSERVATION_KEY.replace("@", "/"), obs)
        set_entry(COBOT_STATUS_KEY.replace("@", "/"), cobot)
        set_entry(COMMAND_KEY.replace("@", "/"), None)
        set_entry(BATTERY_LOW_KEY.replace("@", "/"), self.supervisor.battery_low)
        set_entry(TIME_LOW_KEY.replace("@", "/"), self.time_low)
        airborne = obs.navdata.state != FlightState.LANDED
        self._flew = self._flew or airborne
        self.context.account(self.context.frame_period_s, cobot.state == CoBotState.MOVING, airborne)
        turned = self._update_heading(obs)
        if obs.navdata.attitude is not None:
            self.context.attitudes.record(backend.now_ns(), obs.navdata.attitude[:2])
        odometry_quality = None
        if self.odometry is not None:
            step = self.odometry.update(obs.frame, obs.navdata.altitude_m)
            if obs.frame is not None:
                odometry_quality = 0.0 if step is None else step.quality
            if step is not None and step.on_edge:
                self.context.rounding_edges.append(self.ticks)
            x, y = self.context.odometry_position or (0.0, 0.0)
            # Only in level flight: climbing off the deck changes the scale every frame, and
            # a turning frame pair is a rotation, not a shift. Steps go on the map in the
            # take-off frame.
            if step is not None and obs.navdata.state == FlightState.FLYING and not self._turning(turned, backend):
                dx, dy = self.context.body_to_map(step.dx, step.dy)
                x, y = x + dx, y + dy
                self.context.odometry_path_m += math.hypot(dx, dy)
            self.context.odometry_position = (x, y)
        self._watchdog.arm()
        try:
            # BT.CPP's Tree::tickOnce(): re-ticked at once on a wake-up
            tick_once(self.root, self.groot.ended if self.groot is not None else None)
        except (PortError, TickOverrun):
            raise
        except Exception as exc:   # a node's own failure (a script, a leaf, a user's module)
            raise NodeFailure(exc) from exc
        finally:
            self._watchdog.disarm()
        issued = storage.get(COMMAND_KEY.replace("@", "/"))
        command, source = issued if issued is not None else (VelocityCommand.hover(), "runner")
        link = backend.drone.link()
        verdict = self.supervisor.review(obs, command, source, self.context.odometry_position, link,
                                         odometry_quality)
        # At the drone's wire precision: what is sent, logged and compared on replay.
        command, source = verdict.command, verdict.source
        if self.wire_precision:
            command = command.at_wire_precision()
        if verdict.abort is None:      # once the supervisor lands the drone, nothing else is sent
            backend.drone.send(command)
            if command.yaw_rate != 0.0:
                self._yaw_commanded_ns = backend.now_ns()
        self.supervisor.sent(backend.now_ns())
        self._abort = verdict.abort
        truth = backend.truth()
        if truth is not None:
            self._track(truth)
        if self.context.coverage:
            self.coverage.tick(obs, backend.floor_seen(truth, self.context.object_size_m / 2) if truth else None,
                               (truth.drone.x, truth.drone.y) if truth else None)
        tick = Tick(self.ticks, backend.now_ns(), obs, cobot, command, source, self.root, self.context, truth, link)
        for observer in self.observers:
            observer(tick)
        self.ticks += 1
        backend.advance()

    @property
    def time_low(self) -> bool:
        """Is the mission time left down to the return reserve?"""
        return self.backend.now_ns() - self._start_ns >= self.time_limit_ns - self.return_reserve_ns

    def _plans_coverage(self) -> bool:
        return any(leaf.plans_coverage() for leaf in _leaves(self.root))

    def _incomplete(self) -> str | None:
        """Why "not found" cannot be said: the areas left short of the coverage target."""
        if not self._plans_coverage():
            return None
        short = [c for c in self.coverage.report(self.time_low, False) if not c.searched]
        if not short:
            return None
        return "target not found; not fully searched: " + ", ".join(
            f"{c.area} {c.seen_pct:.0f} % ({c.short_because})" for c in short)

    def _turning(self, turned_rad: float, backend: Backend) -> bool:
        """Was this tick's frame pair a rotation (its odometry step left out)?"""
        if turned_rad <= TURNING_RAD_PER_TICK:
            return False
        told = (self._yaw_commanded_ns is not None
                and (backend.now_ns() - self._yaw_commanded_ns) * 1e-9 <= YAW_SETTLE_S)
        return told or turned_rad > UNCOMMANDED_TURN_RAD_PER_TICK

    def _update_heading(self, obs: Observation) -> float:
        """The drone's yaw since take-off (MissionContext.heading_rad) from the IMU; returns
        how far it turned since the last tick (rad)."""
        context = self.context
        attitude = obs.navdata.attitude
        if context.takeoff_yaw_rad is None or attitude is None:
            return 0.0
        previous = context.heading_rad
        context.heading_rad = heading_change(attitude[2], context.takeoff_yaw_rad)
        return abs(math.remainder(context.heading_rad - previous, math.tau))

    def _track(self, truth) -> None:
        xy = (truth.drone.x, truth.drone.y)
        if self._last_xy is not None:
            self._path += math.dist(xy, self._last_xy)
        self._last_xy = xy
        if self._target_truth is None and self.target in self.context.sightings:
            self._target_truth = xy

    def _verdict(self) -> tuple[str, str]:
        searched = self._flew and _searches(self.root, self.target)
        if self.root.status == Status.FAILURE:
            leaf = failing_leaf(self.root)
            why = f"{leaf.name}: {leaf.feedback_message}" if leaf is not None and leaf.feedback_message else (
                leaf.name if leaf is not None else "the tree failed")
            if isinstance(leaf, MissionLeaf) and leaf.failed_on_flight_state():
                # known only in flight (the check before flight refuses what is certain): where it was written
                why = f"{node_where(leaf)}: {leaf.feedback_message}"
            if searched and self.target not in self.context.sightings:
                short = self._incomplete()
                return ("incomplete", short) if short else ("not_found", "target not found")
            return "failed", why
        if self.supervisor.battery_low and self._centres_on(self.target) and not self.context.centred_on(self.target):
            return "aborted", "battery low: search halted, flew home"
        if searched and self.target not in self.context.sightings:
            short = self._incomplete()
            return ("incomplete", short) if short else ("not_found", "target not found")
        if self._centres_on(self.target) and not self.context.centred_on(self.target):
            return "failed", "target seen but lost before the drone centred over it"
        return "succeeded", "mission complete"

    def _centres_on(self, marker: str) -> bool:
        return any(leaf.centring_marker() == marker for leaf in _leaves(self.root))

    def _safe_landing(self, reason: str, observed: bool = True) -> None:
        """Make sure the drone ends on the ground: land and wait (mission time: simulated or
        wall) for navdata to say it is down. While `observed`, each tick of the landing goes
        to the observers (phase "landing": the log holds the landing, after the tree's
        ticks); an observer that fails then is dropped, never the landing."""
        drone = self.backend.drone
        obs = drone.read()       # logged as the landing's first tick: a live video stream has no gaps
        if obs.navdata.state == FlightState.LANDED:
            return
        drone.land()
        if self.backend.replayed:     # a log cannot fly on past its last tick
            return
        self.context.log(self.backend.now_ns(), "runner", f"safety landing where the drone is ({reason})", "warning")
        observers = list(self.observers) if observed else []
        index = self.ticks
        deadline = self.backend.now_ns() + int(LANDING_GRACE_S * 1e9)
        while True:
            down = obs.navdata.state == FlightState.LANDED or self.backend.now_ns() >= deadline
            hover = VelocityCommand.hover()
            if not down:
                drone.send(hover)
            if observers:             # the touch-down's tick too
                tick = Tick(index, self.backend.now_ns(), obs, self.backend.cobot.read(), hover, "SafetyLanding",
                            self.root, self.context, self.backend.truth(), drone.link(), "landing", reason)
                for observer in list(observers):
                    try:
                        observer(tick)
                    except Exception:   # noqa: BLE001 - a broken log must not keep the drone up
                        observers.remove(observer)
                index += 1
            if down:
                break
            self.backend.advance()
            obs = drone.read()

    def _result(self, status: str, reason: str, start_ns: int, wall: float) -> MissionResult:
        landing = self.backend.landing()
        mission_s = (self.backend.now_ns() - start_ns) * 1e-9
        sighting = self.context.sightings.get(self.target)
        landed = self.backend.drone.read().navdata.state == FlightState.LANDED
        if status == "succeeded" and landing is not None and landing.surface != "cobot" and \
                any(leaf.RIDES_COBOT for leaf in _leaves(self.root)):
            status, reason = "failed", "landed on the floor, not on the CoBot"
        if status == "succeeded" and sighting is not None:
            reason = "target found" + (", landed on the CoBot" if landing and landing.surface == "cobot" else "")
        located = self.context.located.get(self.target)
        truth = self.backend.marker_position(self.target)
        return MissionResult(
            status=status, reason=reason, found=sighting is not None,
            target_seen_px=(sighting.u, sighting.v) if sighting else None,
            target_seen_s=(sighting.stamp_ns - start_ns) * 1e-9 if sighting else None,
            target_seen_m=self._target_truth,
            centred=self.context.centred_on(self.target),
            landed=landed,
            landed_on_cobot=(landing.surface == "cobot") if landing is not None else None,
            landing_error_m=landing.pad_error_m if landing is not None else None,
            mission_time_s=mission_s, ticks=self.ticks, wall_time_s=wall,
            real_time_factor=mission_s / wall if wall > 0 else math.inf,
            path_length_m=self._path if self._last_xy is not None else None,
            tree_status=self.root.status.value,
            commands_conflicting=self.context.commands_conflicting,
            events=[{"t_s": (e.stamp_ns - start_ns) * 1e-9, "level": e.level, "node": e.node, "text": e.text}
                    for e in self.context.events],
            areas=[visit_dict(v, start_ns) for v in self.context.area_visits],
            found_in=located.area if located is not None else None,
            target_map_m=(float(located.x), float(located.y)) if located is not None else None,
            target_true_m=truth,
            target_true_area=self.backend.area_at(*truth) if truth is not None else None,
            target_map_error_m=float(math.dist((located.x, located.y), truth)) if located and truth else None,
            target_located_s=(located.stamp_ns - start_ns) * 1e-9 if located is not None else None,
            coverage=[c.to_dict() for c in self.coverage.report(self.time_low, truth is not None)],
            **milestones_dict(self.context.milestones, start_ns))
