"""Damaged logs: a flipped byte is caught by CRC as a one-sentence LogError, a truncated
file (cut anywhere, or left by a killed process) is salvaged up to its last complete record
and says so, and the ticks that survived still replay identically."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader

from logs.reader import LogError, McapLog, log_info, verify
from mission.replay import check

GOLDEN = Path(__file__).parent / "golden" / "cobot_search.mcap"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def golden_copy(tmp_path) -> Path:
    path = tmp_path / "copy.mcap"
    shutil.copyfile(GOLDEN, path)
    return path


def _chunks(path: Path):
    with open(path, "rb") as f:
        return make_reader(f).get_summary().chunk_indexes


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9])
def test_a_flipped_byte_in_a_chunk_is_caught_by_crc(golden_copy, where):
    chunk = _chunks(golden_copy)[len(_chunks(golden_copy)) // 2]
    # Inside the chunk's compressed records (after its header fields).
    header = chunk.chunk_length - chunk.compressed_size
    offset = chunk.chunk_start_offset + header + int(chunk.compressed_size * where)
    data = bytearray(golden_copy.read_bytes())
    data[offset] ^= 0x5A
    golden_copy.write_bytes(bytes(data))
    with pytest.raises(LogError, match="damaged") as caught:
        check(golden_copy)
    message = str(caught.value)
    assert "\n" not in message and message.count(". ") == 0
    with pytest.raises(LogError, match="damaged"):
        verify(golden_copy)
    with pytest.raises(LogError):
        with McapLog(golden_copy) as log:
            for _ in log.ticks():
                pass


def test_a_flipped_byte_in_an_attachment_is_caught(golden_copy):
    data = bytearray(golden_copy.read_bytes())
    at = data.find(b"<BehaviorTree")
    assert at > 0
    data[at + 3] ^= 0x01
    golden_copy.write_bytes(bytes(data))
    with pytest.raises(LogError, match="attachment 'mission.xml'"):
        check(golden_copy)


def test_the_golden_log_verifies():
    verify(GOLDEN)


@pytest.mark.parametrize("fraction", [0.35, 0.7, 0.97])
def test_a_truncated_file_is_salvaged_and_reported(golden_copy, fraction):
    full = log_info(GOLDEN)
    size = golden_copy.stat().st_size
    with open(golden_copy, "r+b") as f:
        f.truncate(int(size * fraction))
    info = log_info(golden_copy)
    assert info.truncated and not info.indexed
    assert 0 < info.ticks < full.ticks
    assert any(f"{info.ticks} complete ticks survived" in note for note in info.notes)
    assert info.result is None and info.metadata["cosearch.run"]["seed"] == full.metadata["cosearch.run"]["seed"]
    report = check(golden_copy)
    assert report.identical and report.truncated and report.ticks == info.ticks


def test_a_file_cut_inside_its_header_is_a_log_error(golden_copy):
    with open(golden_copy, "r+b") as f:
        f.truncate(5)
    with pytest.raises(LogError, match="not an MCAP file"):
        log_info(golden_copy)


KILLER = textwrap.dedent("""
    import os, signal, sys
    from mission.missions import sim_mission
    from mission.recording import record_mission

    def killer(tick):
        if tick.index == 60:
            os.kill(os.getpid(), signal.SIGKILL)     # no finally, no atexit: as a crash

    mission = sim_mission("centre_on_marker", "centre", seed=2, noise="nominal", observers=[killer])
    record_mission(mission, sys.argv[1])
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_a_log_left_by_a_killed_process_is_read_to_its_last_complete_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.run([sys.executable, "-c", KILLER, str(path)], cwd=ROOT, capture_output=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    info = log_info(path)
    assert info.truncated and 0 < info.ticks <= 60
    assert info.attachments and "cosearch.run" in info.metadata
    report = check(path)
    assert report.identical and report.ticks == info.ticks
