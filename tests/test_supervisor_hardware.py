"""The safety supervisor on a live backend: a Tello EDU emulator on 127.0.0.1 that goes
silent mid-flight, and Ctrl-C during a real-time `cosearch run --drone`. Each must end with
the drone landed and, for the CLI, with the log closed and saying why."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import threading
import time

import pytest
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from logs import messages as m

from robots.interfaces import FlightState
from tests.emulators.tello import TelloEmulator

pytestmark = pytest.mark.skipif(importlib.util.find_spec("av") is None,
                                reason="PyAV is not installed: pip install 'cosearch[tello]'")


@pytest.fixture
def emulator(tello_emulator):
    return tello_emulator


def url_of(emu: TelloEmulator) -> str:
    return (f"tello://127.0.0.1?command_port={emu.command_port}&state_port={emu.state_port}"
            f"&video_port={emu.video_port}&local_command_port=0")   # 8889 may be taken by a parallel run


def when_flying(emu: TelloEmulator, action, after_s: float) -> threading.Thread:
    """Run `action` once the emulated drone has flown for `after_s` seconds."""
    def watch() -> None:
        if emu.physics.wait_until(lambda s: s.state == FlightState.FLYING, 20.0) is not None:
            time.sleep(after_s)
            action()
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_link_loss_hovers_then_lands_and_ends_the_mission(emulator, tmp_path):
    from mission.recording import record_mission
    from mission.replay import check
    from mission.config import load_config
    from mission.missions import hardware_mission
    from mission.supervisor import SafetyLimits

    config = load_config().with_overrides(safety=SafetyLimits(link_timeout_s=1.0, link_grace_s=1.0))
    mission = hardware_mission("forward_search", url_of(emulator), config=config)
    when_flying(emulator, emulator.go_silent, after_s=1.0)
    log = tmp_path / "link-loss.mcap"
    result = record_mission(mission, log)
    # The log holds the link ages the supervisor acted on, so the flight replays identically,
    # supervisor interventions included.
    report = check(log)
    assert report.identical, report.summary()
    assert result.status == "aborted" and result.reason.startswith("supervisor: link lost"), result.reason
    texts = [e["text"] for e in result.events if e["node"] == "supervisor"]
    assert any(t.startswith("link lost: no") and t.endswith("hovering") for t in texts), texts
    assert any("landing" in t for t in texts), texts
    # The drone heard the land although it had stopped talking, and is down.
    assert emulator.physics.wait_for_command("land", 5.0) is not None
    assert emulator.physics.wait_until(lambda s: s.state == FlightState.LANDED, 10.0) is not None


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_during_a_real_flight_lands_and_closes_the_log(emulator, tmp_path, capsys, sig, code):
    """Ctrl-C, a service manager's SIGTERM and a closed terminal's SIGHUP all end the flight
    the same way: the land sent at once (not the firmware's 15 s timeout), the log closed
    with the reason, result.json written, and the shell's exit code for the signal."""
    from logs.reader import McapLog
    from mission.cli import main

    main_thread = threading.main_thread().ident
    sent: list[float] = []

    def send() -> None:
        sent.append(time.monotonic())
        signal.pthread_kill(main_thread, sig)

    when_flying(emulator, send, after_s=1.5)
    log = tmp_path / "mission.mcap"
    # A signal this suite inherited as ignored (nohup: SIGHUP; a background job: SIGINT)
    # stays ignored by design (mission.runner); the test is of one that is not.
    previous = signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
    try:
        code_seen = main(["run", "forward_search", "--drone", url_of(emulator), "--log", str(log),
                          "--out", str(tmp_path)])
    finally:
        signal.signal(sig, previous)
    assert code_seen == code
    name = signal.Signals(sig).name
    assert f"aborted: stopped by {name}" in capsys.readouterr().out
    land = emulator.physics.wait_for_command("land", 5.0)
    assert land is not None and land.wall_ns * 1e-9 - sent[0] < 1.0
    assert emulator.physics.wait_until(lambda s: s.state == FlightState.LANDED, 10.0) is not None
    with McapLog(log) as mcap:          # a complete, indexed log that says why it stopped
        assert mcap.indexed
        meta = mcap.metadata()
        landing = [t for t in mcap.ticks() if t.phase == "landing"]
    # ... and holds the landing, down to the touch-down the drone reported.
    assert landing and {t.landing_reason for t in landing} == {f"stopped by {sig.name}"}
    assert landing[-1].navdata.state == FlightState.LANDED
    result = {k: json.loads(v) for k, v in meta["cosearch.result"].items()}
    assert result["status"] == "aborted" and result["reason"] == f"stopped by {name}"
    assert result["stopped_by"] == name
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["stopped_by"] == name and saved["landed"] is True
    assert meta["cosearch.run"]["clock"] == "wall"
    assert os.path.getsize(log) > 0


class StallOnce(Behaviour):
    """Holds the tick loop for `stall_s` once, on its first tick (a stuck leaf), then succeeds."""

    def __init__(self, stall_s: float) -> None:
        super().__init__("StallOnce")
        self.stall_s = stall_s
        self.stalled_at: float | None = None

    def update(self) -> Status:
        if self.stalled_at is None:
            self.stalled_at = time.monotonic()
            time.sleep(self.stall_s)
        return Status.SUCCESS


def test_a_stuck_tick_in_flight_gets_a_hover_from_the_watchdog_and_the_flight_ends_landed(emulator):
    from behaviours import FlyLeg, Land, TakeOff
    from mission.bt import Sequence
    from mission.config import load_config
    from mission.hardware import HardwareBackend
    from mission.missions import build_context
    from mission.runner import MissionRunner
    from robots.clock import WallClock
    from robots.profiles import load_profile
    from robots.tello import from_url

    profile = load_profile("tello")
    clock = WallClock()
    drone = from_url(url_of(emulator), clock)
    stall = StallOnce(0.8)
    root = Sequence([TakeOff(name="TakeOff", altitude=1.0),
                     FlyLeg(name="Leg", direction="forward", duration=1.0), stall, Land(name="Land")], name="Stall")
    backend = HardwareBackend(drone, None, profile.camera.frame_rate, clock)
    context, odometry = build_context(load_config().with_overrides(profile="tello"), profile, drone, backend.cobot)
    drone.connect()
    try:
        result = MissionRunner(root, context, backend, time_limit_s=40.0, odometry=odometry).run()
    finally:
        drone.close()
    assert result.status == "succeeded" and result.landed
    # While the tick was stuck the drone was told to hover ~0.3 s into the silence.
    def text(c) -> str:
        return c.raw.decode() if isinstance(c.raw, bytes) else str(c.raw)

    during = [c for c in emulator.physics.commands if c.kind == "move"
              and stall.stalled_at <= c.wall_ns * 1e-9 < stall.stalled_at + stall.stall_s]
    hovers = [c for c in during if text(c).split() == ["rc", "0", "0", "0", "0"]]
    assert hovers, [text(c) for c in during]
    # (the backend's own keep-alive would only hover after 0.5 s)
    assert 0.2 <= hovers[0].wall_ns * 1e-9 - stall.stalled_at <= 0.45
    assert any(e["node"] == "supervisor" and "watchdog" in e["text"] for e in result.events)


def test_a_hardware_flight_logs_the_access_units_the_drone_sent_and_replays(emulator, tmp_path):
    from mission.recording import record_mission
    from logs.reader import McapLog
    from mission.replay import check
    from mission.config import load_config
    from mission.missions import hardware_mission

    config = load_config().with_overrides(mission_time_s=3.0)
    mission = hardware_mission("forward_search", url_of(emulator), config=config)
    log = tmp_path / "tello.mcap"
    record_mission(mission, log)
    with McapLog(log) as opened:
        ticks = list(opened.ticks())
    logged = [unit for tick in ticks for unit in tick.video]
    # Never decoded and re-encoded: the bytes the emulator put on the wire, in order.
    assert logged == emulator.units_sent[:len(logged)]
    # The 3 s mission and its landing at the camera's 30 Hz: 161 ticks and 163 access units
    # measured with the machine's two cores shared four ways; bounded at about 1/1.5 of that.
    assert len(ticks) >= 100 and len(logged) >= 100, (len(ticks), len(logged))
    assert len(logged) >= sum(t.frame_state == m.FRAME_LOGGED for t in ticks)
    assert sum(t.frame is not None for t in ticks) >= 0.6 * len(ticks)   # measured 0.90 (before the first keyframe: none)
    report = check(log)
    assert report.identical, report.summary()
