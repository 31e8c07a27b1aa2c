"""Nothing hangs, nothing crashes mid-flight: signals end a simulated mission with a landing,
a result and the shell's exit code; a tree that loops without yielding is stopped by the
tick watchdog; an error at run time (a script's runaway integer or string, a user's leaf
that raises) is one sentence with the node's file:line, a landing and result.json; scripts
cannot write the runner's own blackboard entries. (On the Tello and AR.Drone emulators the
signals are tested in tests/test_supervisor_hardware.py and tests/test_ardrone.py.)"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from logs import messages as m
from logs.reader import McapLog
from mission.cli import main
from mission.replay import check
from robots.interfaces import FlightState

TAKEOFF = '<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence><TakeOff/>{body}<Land/></Sequence></BehaviorTree></root>'


def _tree(tmp_path: Path, body: str, name: str = "tree.xml") -> Path:
    path = tmp_path / name
    path.write_text(TAKEOFF.format(body=body).replace("><", ">\n<"), encoding="utf-8")
    return path


def _line(path: Path, tag: str) -> int:
    """The line of the first element `<tag` in the file."""
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if f"<{tag}" in line)


def _run(tmp_path: Path, tree: Path, *extra: str) -> tuple[int, dict]:
    out = tmp_path / "run"
    code = main(["run", str(tree), "--out", str(out), "--time-limit", "20", *extra])
    return code, json.loads((out / "result.json").read_text())


def _default_signals() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)])
def test_a_signal_lands_the_simulated_drone_and_keeps_the_result_and_the_log(tmp_path, sig, code):
    out = tmp_path / "run"
    # With the signals' default dispositions, whatever this suite was started under (nohup
    # ignores SIGHUP, a background job SIGINT, and a child inherits that).
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "run", "forward_return_land", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals)
    # The progress prints a line every 10 s of mission time off a terminal: signal once in flight.
    assert proc.stdout is not None
    deadline = time.monotonic() + 120
    for line in proc.stdout:
        if "t   10.0 s" in line or time.monotonic() > deadline:
            break
    proc.send_signal(sig)
    rest, err = proc.communicate(timeout=120)
    name = signal.Signals(sig).name
    assert proc.returncode == code, rest + err
    assert f"aborted: stopped by {name}" in rest and "Traceback" not in err
    result = json.loads((out / "result.json").read_text())
    assert result["stopped_by"] == name and result["landed"] is True and result["status"] == "aborted"
    with McapLog(out / "mission.mcap") as log:
        info = log.info()
        assert info.indexed
        logged = {k: json.loads(v) for k, v in log.metadata()["cosearch.result"].items()}
        landing = [t for t in log.ticks([m.NAVDATA, m.COBOT, m.CMD_VEL, m.BT_STATUS]) if t.phase == "landing"]
    assert logged["reason"] == f"stopped by {name}" and logged["landed"] is True
    # The landing is in the log, after the tree's ticks, down to the touch-down; the tree's
    # ticks replay as flown, the landing left out (the runner's, not the tree's).
    assert info.ticks == logged["ticks"] and info.landing_ticks == len(landing) > 10
    assert {t.landing_reason for t in landing} == {f"stopped by {name}"}
    assert landing[0].navdata.state != FlightState.LANDED and landing[-1].navdata.state == FlightState.LANDED
    assert landing[0].index == logged["ticks"] and all(t.source == "SafetyLanding" for t in landing)
    report = check(out / "mission.mcap")
    assert report.identical and report.ticks == logged["ticks"], report.summary()


@pytest.mark.parametrize("body, node", [
    ('<Repeat num_cycles="-1"><AlwaysSuccess/></Repeat>', "Repeat num_cycles=-1"),
    ('<RetryUntilSuccessful num_attempts="-1"><AlwaysFailure/></RetryUntilSuccessful>',
     "RetryUntilSuccessful num_attempts=-1"),
])
def test_a_loop_seen_to_never_yield_is_refused_before_flight(tmp_path, capsys, body, node):
    tree = _tree(tmp_path, body)
    assert main(["tree", "validate", str(tree)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"cosearch: {tree}: line {_line(tree, node.split()[0])}: {node} over children that always "
                   "finish in the tick they start (no action that runs, no Delay) would loop forever within one "
                   "tick; bound the loop or put a node that waits under it")
    assert main(["run", str(tree), "--out", str(tmp_path / "run")]) == 2 and not (tmp_path / "run").exists()


def test_bounded_loops_and_loops_over_actions_still_validate(tmp_path):
    # KeepRunningUntilFailure yields RUNNING after each success (BT.CPP), so it never hangs.
    for body in ('<Repeat num_cycles="3"><AlwaysSuccess/></Repeat>',
                 '<KeepRunningUntilFailure><AlwaysSuccess/></KeepRunningUntilFailure>',
                 '<Repeat num_cycles="-1"><Sequence><AlwaysSuccess/><Hover duration="0.1"/></Sequence></Repeat>',
                 '<RetryUntilSuccessful num_attempts="-1"><Delay delay_msec="10"><AlwaysFailure/></Delay>'
                 '</RetryUntilSuccessful>'):
        assert main(["tree", "validate", str(_tree(tmp_path, body))]) == 0, body


def test_a_loop_known_only_in_flight_is_stopped_by_the_watchdog_and_the_drone_lands(tmp_path):
    """num_cycles from the blackboard (-1, set by a script): no check can see it, so the
    tick watchdog stops it after 2 s of wall time and the supervisor lands the drone."""
    tree = _tree(tmp_path, '<Script code="n := -1"/><Repeat num_cycles="{n}"><AlwaysSuccess/></Repeat>')
    started = time.monotonic()
    code, result = _run(tmp_path, tree)
    assert time.monotonic() - started < 60
    assert code == 1 and result["status"] == "failed" and result["landed"] is True
    assert result["reason"].startswith(f"{tree}:"), result["reason"]
    assert result["reason"].endswith("one tick ran for more than 2 s of wall time without yielding (a loop that "
                                     "cannot make progress), so the watchdog stopped it")


@pytest.mark.parametrize("body, expected", [
    ('<Script code="x := 2"/>' + '<Script code="x *= x"/>' * 12, "integer overflow"),
    ('<Script code="s := \'ab\'"/><Repeat num_cycles="40"><Script code="s = s .. s"/></Repeat>',
     "the string grows past 1,000,000 characters"),
])
def test_a_runaway_script_ends_the_flight_with_one_sentence_and_a_landing(tmp_path, body, expected):
    code, result = _run(tmp_path, _tree(tmp_path, body))
    assert code == 1 and result["status"] == "failed" and result["landed"] is True
    assert result["reason"].startswith(str(tmp_path / "tree.xml") + ":") and expected in result["reason"]
    assert "\n" not in result["reason"]


def test_a_users_leaf_that_raises_ends_the_flight_with_its_file_and_line(tmp_path):
    leaves = tmp_path / "my_leaves.py"
    leaves.write_text(
        "from py_trees.common import Status\n"
        "from behaviours import MissionLeaf\n\n\n"
        "class Explode(MissionLeaf):\n"
        "    \"\"\"Raises on its first tick (a bug in a user's leaf).\"\"\"\n\n"
        "    def update(self) -> Status:\n"
        "        return {}['missing']\n", encoding="utf-8")
    tree = _tree(tmp_path, "<Explode/>")
    code, result = _run(tmp_path, tree, "--leaves", str(leaves))
    assert code == 1 and result["status"] == "failed" and result["landed"] is True
    assert result["reason"] == f"{tree}:{_line(tree, 'Explode')}: Explode: KeyError at run time: 'missing'"


@pytest.mark.parametrize("key", ["@cmd_vel", "@observation", "@cobot_status", "@battery_low"])
def test_scripts_cannot_write_the_runners_own_entries(tmp_path, capsys, key):
    tree = _tree(tmp_path, f'<Script code="{key} := 1"/>')
    assert main(["tree", "validate", str(tree)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"line {_line(tree, 'Script')}: Script: port 'code': the script assigns {key}" in err
    assert main(["run", str(tree), "--out", str(tmp_path / "run")]) == 2
    assert not (tmp_path / "run").exists()        # refused before anything flew or was written


def test_the_watchdog_leaves_ordinary_ticks_alone(tmp_path):
    code, result = _run(tmp_path, _tree(tmp_path, '<Hover duration="1.0"/>'))
    assert code == 0 and result["status"] == "succeeded", result["reason"]



@pytest.mark.parametrize("command", [["tree", "validate"], ["run"]])
def test_a_tree_path_that_is_a_fifo_is_refused_without_blocking(tmp_path, command):
    import os
    fifo = tmp_path / "tree.xml"
    os.mkfifo(fifo)
    extra = ["--no-log", "--out", str(tmp_path / "run")] if command == ["run"] else []
    # Opened for reading, a FIFO with no writer blocks for ever: the timeout is the test.
    done = subprocess.run([sys.executable, "-m", "mission.cli", *command, str(fifo), *extra],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == f"cosearch: {fifo}: is a named pipe (FIFO), not a regular file; expected a tree XML file"
    assert not (tmp_path / "run").exists()


def test_an_observer_that_fails_during_the_safety_landing_never_keeps_the_drone_up():
    """The landing's ticks go to the observers (the recorder); one that raises then (a full
    disk, a closed log) is dropped and the landing goes on to the touch-down."""
    from mission.missions import sim_mission

    seen: list[str] = []

    def breaks_on_the_landing(tick) -> None:
        seen.append(tick.phase)
        if tick.phase == "landing":
            raise OSError("no space left on device")

    mission = sim_mission("forward_return_land", observers=[breaks_on_the_landing], time_limit_s=8.0)
    result = mission.run()
    assert result.status == "timeout" and result.landed is True
    assert seen.count("landing") == 1 and seen[-1] == "landing"   # asked once, then dropped
    assert mission.sim.drone.read().navdata.state == FlightState.LANDED
