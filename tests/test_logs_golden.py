"""The committed golden log (tests/golden/forward_search.mcap, `python -m logs.make_golden`)
guards the log format: this version must read it and replay it identically, or say which
version wrote it. Also the log commands of the CLI, on it."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2

from logs import messages as m
from mission.cli import build_parser
from mission.cli.logs import run_log_command
from logs.reader import McapLog, log_info
from logs.testing import assert_replays

GOLDEN = Path(__file__).parent / "golden" / "forward_search.mcap"


def test_the_golden_log_is_small_and_of_this_format():
    assert GOLDEN.stat().st_size < 4_000_000
    info = log_info(GOLDEN)
    run = info.metadata["cosearch.run"]
    assert run["format_version"].split(".")[0] == m.FORMAT_VERSION.split(".")[0], (
        f"the golden log was written in format {run['format_version']} by cosearch {run['cosearch_version']}")
    assert info.indexed and not info.truncated and info.replayable
    assert info.result["status"] == "succeeded" and info.ticks == info.result["ticks"]
    assert info.topics[m.IMAGE] < info.ticks          # it holds dropped frames


def test_the_golden_log_reads_as_typed_ticks():
    with McapLog(GOLDEN) as log:
        ticks = list(log.ticks())
    assert [t.index for t in ticks] == list(range(len(ticks)))
    assert all(b.stamp_ns > a.stamp_ns for a, b in zip(ticks, ticks[1:]))
    assert {t.frame_state for t in ticks} == {m.FRAME_LOGGED, m.FRAME_DROPPED}
    assert any(t.detections.get("target") for t in ticks)
    assert all(t.truth is not None for t in ticks)
    assert ticks[0].events and ticks[0].events[0][1] == "TakeOff"
    sources = {t.source for t in ticks}
    assert {"ForwardLeg", "CentreOnTarget", "HoverOverTarget"} <= sources
    assert ticks[-1].tree_status.root_status == "SUCCESS"


def test_the_golden_log_replays_identically():
    report = assert_replays(GOLDEN)
    assert report.ticks == log_info(GOLDEN).ticks


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = run_log_command(build_parser().parse_args(list(argv)), out=out, err=err)
    return code, out.getvalue(), err.getvalue()


def test_cli_replay_identical_diverged_and_bad_file(tmp_path):
    code, out, _ = _cli("replay", str(GOLDEN))
    ticks = log_info(GOLDEN).ticks
    assert code == 0 and out.splitlines()[0] == f"{ticks} ticks replayed, identical"
    from logs.reader import read_attachments
    xml = read_attachments(GOLDEN)["mission.xml"].decode()
    edited = tmp_path / "edited.xml"
    edited.write_text(xml.replace('distance="3.0"', 'distance="0.5"', 1), encoding="utf-8")
    assert 'distance="0.5"' in edited.read_text()
    code, out, _ = _cli("replay", str(GOLDEN), "--tree", str(edited))
    assert code == 1 and "diverged at tick" in out
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log at all")
    code, out, err = _cli("replay", str(bad))
    assert code == 2 and err.strip().count("\n") == 0 and "not an MCAP file" in err
    code, _, err = _cli("replay", str(tmp_path / "missing.mcap"))
    assert code == 2 and "no such file" in err


def test_cli_log_info(tmp_path):
    code, out, _ = _cli("log", "info", str(GOLDEN))
    assert code == 0 and "complete, indexed" in out and "/camera/image" in out and "result: succeeded" in out
    code, out, _ = _cli("log", "info", str(GOLDEN), "--json")
    data = json.loads(out)
    assert code == 0 and data["ticks"] > 0 and data["truncated"] is False
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(GOLDEN.read_bytes()[: GOLDEN.stat().st_size // 2])
    code, out, _ = _cli("log", "info", str(cut))
    assert code == 0 and "truncated" in out and "complete ticks survived" in out


def test_cli_log_export_video(tmp_path):
    video = tmp_path / "out.mp4"
    code, out, _ = _cli("log", "export", str(GOLDEN), "--video", str(video))
    assert code == 0 and video.stat().st_size > 0
    capture = cv2.VideoCapture(str(video))
    frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = capture.read()
    capture.release()
    assert ok and frame.shape == (360, 640, 3) and frames == log_info(GOLDEN).ticks
    code, _, err = _cli("log", "export", str(GOLDEN), "--video", str(tmp_path / "out.avi"))
    assert code == 2 and ".mp4" in err


def test_cli_log_without_an_action_is_a_usage_error():
    code, _, err = _cli("log")
    assert code == 2 and "expected an action" in err
