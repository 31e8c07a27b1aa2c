"""Broken MCAP logs: a log cut short is salvaged and says so; a flipped bit anywhere is
reported as damage in one sentence with exit 2, never read as if the log said so (a
damaged index must not turn into a replay "divergence", a damaged summary into wrong
counts); a file that is not a cosearch log is one sentence; never a traceback or a hang.

The damage is done to copies of tests/golden/forward_search.mcap (foxglove-sdk's writer,
as `cosearch run` writes) and of its first 30 ticks rewritten in small chunks (where what
survives a cut is read back, or a replay runs: quicker), at every region boundary (each
record type's opcode, length, body and last byte; the magic at both ends; the footer)
and at random offsets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.opcode import Opcode

from logs.mcap_layout import walk_records
from logs.reader import LogError, McapLog
from tests.badinput import (GOLDEN, assert_no_crash, assert_one_sentence, fuzz_settings, rewrite_log,
                            run_cli)

OPCODES = {v: k for k, v in vars(Opcode).items() if isinstance(v, int)}
RECORD_TYPES = ("HEADER", "METADATA", "ATTACHMENT", "CHUNK", "MESSAGE_INDEX", "DATA_END", "SCHEMA", "CHANNEL",
                "STATISTICS", "CHUNK_INDEX", "ATTACHMENT_INDEX", "METADATA_INDEX", "SUMMARY_OFFSET", "FOOTER")
FLIP_NAMES = ["magic_start_0", "magic_start_7", "magic_end_0", "magic_end_7"] + [
    f"{t}.{part}" for t in RECORD_TYPES for part in ("opcode", "length", "length_high", "body", "last")]
CUT_NAMES = ["empty", "in_magic", "after_magic", "in_end_magic", "before_end_magic", "in_footer"] + [
    f"{t}.{part}" for t in RECORD_TYPES for part in ("start", "in_header", "in_body", "end")]


class Log:
    """A log's bytes and where its records are: the damage is done to copies."""

    def __init__(self, path: Path) -> None:
        from mcap.reader import make_reader

        self.path = path
        self.data = path.read_bytes()
        self.size = len(self.data)
        self.records = list(walk_records(path))
        by_type: dict[str, list[tuple[int, int]]] = {}
        for offset, opcode, length in self.records:
            by_type.setdefault(OPCODES[opcode], []).append((offset, length))
        assert set(RECORD_TYPES) <= set(by_type), sorted(by_type)
        # a middle one of the many (chunks, indexes)
        self.regions = {name: found[len(found) // 2] for name, found in by_type.items()}
        self.flips = {"magic_start_0": 0, "magic_start_7": 7, "magic_end_0": self.size - 8,
                      "magic_end_7": self.size - 1}
        self.cuts = {"empty": 0, "in_magic": 5, "after_magic": 8, "in_end_magic": self.size - 3,
                     "before_end_magic": self.size - 8, "in_footer": self.size - 20}
        for name, (offset, length) in self.regions.items():
            self.flips.update({f"{name}.opcode": offset, f"{name}.length": offset + 1,
                               f"{name}.length_high": offset + 8, f"{name}.body": offset + 9 + length // 2,
                               f"{name}.last": offset + 9 + length - 1})
            self.cuts.update({f"{name}.start": offset, f"{name}.in_header": offset + 5,
                              f"{name}.in_body": offset + 9 + length // 2, f"{name}.end": offset + 9 + length})
        self.last_chunk_end = max(o + 9 + n for o, op, n in self.records if op == Opcode.CHUNK)
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        self.ticks = summary.statistics.channel_message_counts[
            next(c.id for c in summary.channels.values() if c.topic == "/bt/status")]
        # What a replay reads and must find damage in: each chunk's compressed records
        # (chunk CRC), each attachment (its CRC), the summary, footer and end magic
        # (summary CRC). The rest (the header, metadata, message indexes, chunk framing) a
        # replay does not read; `log info` checks it with the data-section CRC.
        self.replay_reads = [(c.chunk_start_offset + 9 + c.chunk_length - c.compressed_size,
                              c.chunk_start_offset + 9 + c.chunk_length) for c in summary.chunk_indexes]
        self.replay_reads += [(o, o + 9 + n) for o, op, n in self.records if op == Opcode.ATTACHMENT]
        self.replay_reads.append((min(o for o, op, _ in self.records if op == Opcode.SCHEMA), self.size))

    def flipped(self, offset: int, bit: int = 4) -> bytes:
        data = bytearray(self.data)
        data[offset] ^= 1 << bit
        return bytes(data)


REAL = Log(GOLDEN)          # written by foxglove-sdk, as `cosearch run` writes


@pytest.fixture(scope="module")
def mini(tmp_path_factory) -> Log:
    """The golden log's first 30 ticks in 16 kB chunks (python mcap's writer, every CRC on):
    the same record types in 77 kB, so that reading what survives a cut is quick."""
    return Log(rewrite_log(GOLDEN, tmp_path_factory.mktemp("mini") / "mini.mcap", max_ticks=30, chunk_size=16384))


def _write(tmp_path: Path, data: bytes, name: str = "log.mcap") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _assert_truncation_reported(log: Log, path: Path, cut: int) -> None:
    outcome = run_cli("log", "info", path, "--json")
    if cut < 8:
        assert_one_sentence(outcome, path, "not an MCAP file")
        return
    assert outcome.code == 0, outcome
    info = json.loads(outcome.out)
    assert info["truncated"] and not info["indexed"], info
    assert 0 <= info["ticks"] <= log.ticks, info
    if cut < log.last_chunk_end:
        assert info["ticks"] < log.ticks, info
    assert any(n.startswith("cut short at byte ") for n in info["notes"]), info


# Truncation ---------------------------------------------------------------------------------
@pytest.mark.parametrize("where", CUT_NAMES)
def test_a_log_cut_at_any_region_boundary_is_salvaged_and_says_so(tmp_path, mini, where):
    cut = mini.cuts[where]
    _assert_truncation_reported(mini, _write(tmp_path, mini.data[:cut]), cut)


@fuzz_settings(25)
@given(cut=st.floats(0, 1))
def test_a_log_cut_at_a_random_byte_is_salvaged_and_says_so(tmp_path, mini, cut):
    at = int(cut * (mini.size - 1))
    _assert_truncation_reported(mini, _write(tmp_path, mini.data[:at]), at)


@pytest.mark.parametrize("where", ["CHUNK.in_body", "DATA_END.start", "FOOTER.in_header", "in_end_magic"])
def test_the_real_log_cut_short_says_so_in_its_first_line(tmp_path, where):
    path = _write(tmp_path, REAL.data[:REAL.cuts[where]])
    outcome = run_cli("log", "info", path)
    assert outcome.code == 0 and "truncated: cut short at byte" in outcome.out.splitlines()[0], outcome


def test_a_truncated_log_replays_what_survived_and_says_it_was_cut(tmp_path):
    path = _write(tmp_path, REAL.data[:REAL.size // 6])
    outcome = run_cli("replay", path)
    assert outcome.code == 0 and "identical (the log was cut short" in outcome.out, outcome
    assert 0 < int(outcome.out.split()[0]) < REAL.ticks


def test_exporting_a_truncated_log_says_it_was_cut(tmp_path, mini):
    path = _write(tmp_path, mini.data[:mini.last_chunk_end // 2])
    video = tmp_path / "camera.mp4"
    outcome = run_cli("log", "export", path, "--video", video)
    assert outcome.code == 0 and "cut short" in outcome.out, outcome
    assert video.stat().st_size > 0


# Bit flips ------------------------------------------------------------------------------------
def _damage_line(outcome, path) -> str:
    line = assert_one_sentence(outcome, path)
    assert "damaged" in line or "not an MCAP file" in line, line
    return line


@pytest.mark.parametrize("where", FLIP_NAMES)
def test_a_flipped_bit_in_any_region_is_reported_as_damage(tmp_path, where):
    path = _write(tmp_path, REAL.flipped(REAL.flips[where]))
    _damage_line(run_cli("log", "info", path), path)
    _damage_line(run_cli("log", "info", path, "--verify", "--json"), path)


@fuzz_settings(40)
@given(offset=st.floats(0, 1), bit=st.integers(0, 7))
def test_a_flipped_bit_anywhere_is_reported_by_log_info(tmp_path, offset, bit):
    path = _write(tmp_path, REAL.flipped(int(offset * (REAL.size - 1)), bit))
    _damage_line(run_cli("log", "info", path), path)


@pytest.mark.parametrize("where", ["CHUNK.body", "CHUNK.last", "CHUNK.length", "CHUNK_INDEX.body",
                                   "CHUNK_INDEX.opcode", "STATISTICS.body", "CHANNEL.body", "SCHEMA.length",
                                   "ATTACHMENT.body", "ATTACHMENT.length", "HEADER.length", "METADATA.length",
                                   "METADATA_INDEX.body", "FOOTER.body", "FOOTER.opcode", "magic_end_0",
                                   "magic_start_0"])
def test_replay_of_a_damaged_log_is_exit_2_not_a_divergence(tmp_path, mini, where):
    path = _write(tmp_path, mini.flipped(mini.flips[where]))
    outcome = run_cli("replay", path)
    _damage_line(outcome, path)
    assert "diverged" not in outcome.out and "identical" not in outcome.out


@fuzz_settings(30)
@given(data=st.data(), bit=st.integers(0, 7))
def test_replay_never_reads_a_damaged_chunk_attachment_or_index_as_the_log(tmp_path, mini, data, bit):
    start, end = data.draw(st.sampled_from(mini.replay_reads))
    path = _write(tmp_path, mini.flipped(data.draw(st.integers(start, end - 1)), bit))
    _damage_line(run_cli("replay", path), path)


def test_a_damaged_index_used_to_replay_as_a_divergence(tmp_path):
    # Before the summary CRC was checked, this replayed 253 ticks and then reported the
    # tree as diverging (exit 1), on the real log.
    path = _write(tmp_path, REAL.flipped(REAL.flips["CHUNK_INDEX.opcode"]))
    _damage_line(run_cli("replay", path), path)


def test_export_of_a_damaged_log_writes_no_video(tmp_path, mini):
    path = _write(tmp_path, mini.flipped(mini.flips["CHUNK.body"]))
    video = tmp_path / "camera.mp4"
    assert "damaged" in _damage_line(run_cli("log", "export", path, "--video", video), path)
    assert not video.exists()


def test_the_reader_raises_log_error_for_damage(tmp_path):
    path = _write(tmp_path, REAL.flipped(REAL.flips["CHUNK_INDEX.body"]))
    with pytest.raises(LogError, match="summary fails its CRC check"):
        McapLog(path)
    path = _write(tmp_path, REAL.flipped(REAL.flips["METADATA.body"]))
    with McapLog(path) as log, pytest.raises(LogError, match="data section fails its CRC check"):
        log.info()


def test_the_undamaged_logs_still_read_cleanly(mini):
    for log in (REAL, mini):
        outcome = run_cli("log", "info", log.path, "--verify")
        assert outcome.code == 0 and "complete, indexed" in outcome.out, outcome
    outcome = run_cli("replay", mini.path)
    assert outcome.code == 0 and outcome.out.startswith(f"{mini.ticks} ticks replayed, identical"), outcome


# Files that are not cosearch logs -------------------------------------------------------------
WRONG = {
    "empty": (b"", "not an MCAP file"),
    "seven_bytes": (b"\x89MCAP0\r", "not an MCAP file"),
    "png": (b"\x89PNG\r\n\x1a\n" + b"\x00" * 100, "not an MCAP file"),
    "xml": (b'<root BTCPP_format="4"/>', "not an MCAP file"),
    "yaml": (b"markers: {target: {colour: pink}}\n", "not an MCAP file"),
    "mcap_v1_magic": (b"\x89MCAP1\r\n" + REAL.data[8:], "not an MCAP file"),
}


@pytest.mark.parametrize("name", sorted(WRONG))
@pytest.mark.parametrize("command", ["info", "replay", "export"])
def test_files_that_are_not_mcap_are_one_sentence(tmp_path, name, command):
    data, mention = WRONG[name]
    path = _write(tmp_path, data)
    args = {"info": ("log", "info", path), "replay": ("replay", path),
            "export": ("log", "export", path, "--video", tmp_path / "v.mp4")}[command]
    assert_one_sentence(run_cli(*args), path, mention)


@pytest.mark.parametrize("command", ["info", "replay", "export"])
def test_missing_and_directory_paths_are_one_sentence(tmp_path, command):
    for path, mention in ((tmp_path / "nope.mcap", "no such file"), (tmp_path, "is a directory")):
        args = {"info": ("log", "info", path), "replay": ("replay", path),
                "export": ("log", "export", path, "--video", tmp_path / "v.mp4")}[command]
        assert_one_sentence(run_cli(*args), path, mention)


def _foreign_log(path: Path, *, topics: dict[str, bytes], attach: bool) -> Path:
    """A valid MCAP another program could write: JSON messages on `topics`."""
    from mcap.writer import Writer

    from logs.reader import read_attachments

    with open(path, "wb") as out:
        writer = Writer(out, enable_data_crcs=True)
        writer.start("other", "not cosearch")
        schema = writer.register_schema("Thing", "jsonschema", b"{}")
        ids = {topic: writer.register_channel(topic, "json", schema) for topic in topics}
        for stamp in (1_000, 2_000, 3_000):
            for topic, payload in topics.items():
                writer.add_message(ids[topic], stamp, payload, stamp)
        if attach:
            for name, data in read_attachments(GOLDEN).items():
                writer.add_attachment(0, 0, name, "text/plain", data)
        writer.finish()
    return path


def test_a_valid_mcap_from_another_program_is_described_not_replayed(tmp_path):
    path = _foreign_log(tmp_path / "other.mcap", topics={"/odom": b'{"x": 1}'}, attach=False)
    outcome = run_cli("log", "info", path, "--verify")
    assert outcome.code == 0 and "/odom" in outcome.out, outcome
    assert_one_sentence(run_cli("replay", path), path, "no config.yaml attachment")
    assert_one_sentence(run_cli("log", "export", path, "--video", tmp_path / "v.mp4"), path, "no camera frames")


@pytest.mark.parametrize("payload", [b"{}", b"[]", b'{"tick": "x", "frame": 3}', b"null", b'"text"',
                                     b'{"tick": 1, "nodes": 5, "status": {}}'])
def test_cosearch_topics_with_foreign_messages_are_one_sentence(tmp_path, payload):
    from logs import messages as m

    topics = {topic: payload for topic in (m.BT_STATUS, m.CMD_VEL, m.NAVDATA, m.COBOT)}
    path = _foreign_log(tmp_path / "odd.mcap", topics=topics, attach=True)
    for args in (("replay", path), ("log", "export", path, "--video", tmp_path / "v.mp4")):
        assert_one_sentence(run_cli(*args), path)
    assert_no_crash(run_cli("log", "info", path))


def test_a_log_with_no_complete_tick_is_one_sentence(tmp_path):
    path = rewrite_log(GOLDEN, tmp_path / "empty.mcap", messages=False)
    assert_one_sentence(run_cli("replay", path), path, "no complete tick")
