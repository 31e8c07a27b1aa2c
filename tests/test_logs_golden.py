"""The committed golden log (tests/golden/cobot_search.mcap, `python -m mission.make_golden`)
guards the log format: this version must read it and replay it identically, or say which
version wrote it; the same bytes must decode to the same pixels (a frame hash). The golden
log of format 1.1 (tests/golden/format1_forward_search.mcap) still opens and replays. Also
the log commands of the CLI, on them, and the one sentence for video that cannot be decoded."""

from __future__ import annotations

import io
import json
from pathlib import Path

import hashlib

import cv2
from mcap.reader import make_reader

from logs import messages as m
from mission.cli import build_parser
from mission.cli.logs import run_log_command
from logs.reader import McapLog, decoder_factories, log_info
from robots.video import is_self_contained_keyframe
from mission.testing import assert_replays

GOLDEN = Path(__file__).parent / "golden" / "cobot_search.mcap"
FORMAT1 = Path(__file__).parent / "golden" / "format1_forward_search.mcap"
# sha256 of the BGR bytes of tick 900's frame: H.264 decoding is bit-exact and the colour
# conversion is fixed (robots.video.i420_to_bgr), so every machine gets these pixels.
FRAME_900 = "68cbcf25440be304"


def test_the_golden_log_is_small_and_of_this_format():
    assert GOLDEN.stat().st_size < 4_000_000
    info = log_info(GOLDEN)
    run = info.metadata["cosearch.run"]
    assert run["format_version"].split(".")[0] == m.FORMAT_VERSION.split(".")[0], (
        f"the golden log was written in format {run['format_version']} by cosearch {run['cosearch_version']}")
    assert info.indexed and not info.truncated and info.replayable
    assert info.result["status"] == "succeeded" and info.ticks == info.result["ticks"]
    assert info.topics[m.IMAGE] < info.ticks          # it holds dropped frames
    assert info.schemas[m.IMAGE] == "foxglove.CompressedVideo"
    assert run["world"] == "office" and run["noise"] == "nominal"


def test_the_golden_log_reads_as_typed_ticks():
    with McapLog(GOLDEN) as log:
        ticks = list(log.ticks())
    assert [t.index for t in ticks] == list(range(len(ticks)))
    assert all(b.stamp_ns > a.stamp_ns for a, b in zip(ticks, ticks[1:]))
    assert {t.frame_state for t in ticks} == {m.FRAME_LOGGED, m.FRAME_DROPPED}
    assert all(len(t.video) == 1 and t.frame.shape == (360, 640, 3) for t in ticks if t.frame_state == m.FRAME_LOGGED)
    assert hashlib.sha256(ticks[900].frame.tobytes()).hexdigest()[:16] == FRAME_900
    assert any(t.detections.get("target") for t in ticks)
    assert all(t.truth is not None for t in ticks)
    assert ticks[0].events and ticks[0].events[0][1] == "DriveToSearchArea"
    sources = {t.source for t in ticks}
    assert {"ForwardLeg", "CentreOnTarget", "ReverseTrajectory", "CentreOnHome"} <= sources
    assert ticks[-1].tree_status.root_status == "SUCCESS"
    # Every tick's full status is rebuilt from changes and keyframe snapshots.
    assert len({len(t.tree_status.nodes) for t in ticks}) == 1


def test_the_compact_status_is_small_and_snapshots_on_keyframes():
    with McapLog(GOLDEN) as log:
        statuses = [(json.loads(msg.data), msg.log_time) for _s, channel, msg in
                    make_reader(open(GOLDEN, "rb")).iter_messages([m.BT_STATUS])]
        keyframe_stamps = {msg.log_time for _s, _c, msg, video in make_reader(
            open(GOLDEN, "rb"), decoder_factories=decoder_factories()).iter_decoded_messages([m.IMAGE])
            if is_self_contained_keyframe(video.data)}
    snapshots = {stamp for data, stamp in statuses if data["snapshot"]}
    assert snapshots == keyframe_stamps | {statuses[0][1]}
    size = sum(len(json.dumps(data, separators=(",", ":"))) for data, _ in statuses) / len(statuses)
    assert size < 1000          # bytes a tick, before zstd


def test_the_format_1_golden_log_opens_and_replays_naming_its_version():
    info = log_info(FORMAT1)
    assert info.ticks > 0 and info.schemas[m.IMAGE] == "foxglove.RawImage"
    assert any("written in log format 1.0" in note for note in info.notes)
    from mission.replay import check

    # Recorded before portable numerics, on a CPU whose OpenCV took IPP's AVX-512 path: it
    # replays identically where that path is taken, and elsewhere diverges saying why
    # (tests/test_portability.py pins both under the IPP cells).
    report = check(FORMAT1)
    assert any("log format 1.0" in note for note in report.notes)
    assert any("recorded before portable numerics" in note for note in report.notes)
    if cv2.ipp.useIPP() and "AVX-512" in cv2.ipp.getIppVersion():
        assert report.identical and report.ticks == info.ticks, report.summary()
    else:
        assert not report.identical and "diverged at tick" in report.summary()


def test_a_log_that_starts_mid_gop_gets_one_sentence(tmp_path):
    from tests.badinput import rewrite_log
    mid = rewrite_log(GOLDEN, tmp_path / "mid.mcap", skip_ticks=40, max_ticks=60)
    code, out, err = _cli("replay", str(mid))
    assert code == 2 and err.strip().count("\n") == 0
    assert "tick 40" in err and "starts without a keyframe" in err


def test_undecodable_video_gets_one_sentence_naming_the_tick(tmp_path):
    from foxglove.messages import CompressedVideo
    from tests.badinput import rewrite_log

    def garble(topic: str, tick: int, data: bytes) -> bytes:
        if topic != m.IMAGE or tick != 20:
            return data
        # A P-slice NAL header followed by zeros: what a lost or scrambled packet leaves.
        return CompressedVideo(frame_id=m.CAMERA_FRAME, data=b"\x00\x00\x00\x01\x41" + bytes(50),
                               format="h264").encode()

    bad = rewrite_log(GOLDEN, tmp_path / "bad.mcap", max_ticks=60, edit=garble)
    code, out, err = _cli("replay", str(bad))
    assert code == 2 and err.strip().count("\n") == 0
    assert "tick 20" in err and "cannot be decoded" in err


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


def test_the_annotated_export_is_h264_that_browsers_play_and_the_same_bytes_twice(tmp_path):
    """H.264 (not MPEG-4 Part 2), yuv420p, even size, at the camera's rate; a second export
    of the same log writes the same bytes."""
    import av

    first, second = tmp_path / "a.mp4", tmp_path / "b.mp4"
    for video in (first, second):
        assert _cli("log", "export", str(GOLDEN), "--video", str(video))[0] == 0
    with av.open(str(first)) as container:
        stream = container.streams.video[0]
        codec = stream.codec_context
        assert (codec.name, codec.pix_fmt, stream.width % 2, stream.height % 2) == ("h264", "yuv420p", 0, 0)
        assert codec.profile in ("High", "Main", "Constrained Baseline", "Baseline")
        assert stream.frames == log_info(GOLDEN).ticks and round(float(stream.average_rate)) == 30
        frame = next(container.decode(stream))
        assert (frame.width, frame.height) == (640, 360)
    assert first.read_bytes() == second.read_bytes()


def test_an_odd_sized_frame_is_padded_to_even(tmp_path):
    import av
    import numpy as np

    from logs.mp4 import AnnotatedVideo

    with AnnotatedVideo(tmp_path / "odd.mp4", 30.0) as video:
        for i in range(5):
            video.add(np.full((121, 161, 3), 40 * i, np.uint8))
    with av.open(str(tmp_path / "odd.mp4")) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.width, stream.height, stream.frames) == ("h264", 162, 122, 5)


def test_cli_log_without_an_action_is_a_usage_error():
    code, _, err = _cli("log")
    assert code == 2 and "expected an action" in err


def test_cli_log_export_raw_remuxes_the_logged_h264(tmp_path):
    import av
    video = tmp_path / "raw.mp4"
    code, out, _ = _cli("log", "export", str(GOLDEN), "--video", str(video), "--raw")
    assert code == 0 and "not re-encoded" in out
    with McapLog(GOLDEN) as log:
        logged = [data for _, data in log.access_units()]
    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.width, stream.height) == ("h264", 640, 360)
        packets = [p for p in container.demux(stream) if p.size]
    assert len(packets) == len(logged)
    code, _, err = _cli("log", "export", str(FORMAT1), "--video", str(tmp_path / "old.mp4"), "--raw")
    assert code == 2 and "no H.264 video" in err
