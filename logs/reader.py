"""Reading cosearch MCAP logs back: ticks as typed objects, metadata, attachments, and a
summary (`log_info`), built on the `mcap` package.

Every file gets its own reader and fresh decoder factories (protobuf + JSON): mcap's
protobuf factory caches message classes by schema id, and ids are per file.

Chunk CRCs are always checked, the summary's CRC when a file is opened (mcap's reader
trusts the chunk index and statistics without it), attachment CRCs when they are read,
and `info()` checks the data section's CRC (the header, metadata and record framing have
none of their own). A damaged file is a `LogError` (a ValueError with one sentence),
never half-read silently. A file cut short by a killed process (no summary,
no footer) is read up to its last complete record: the indexed reader is tried first,
and when the footer is missing the file is streamed, stopping before the first record
that does not fit in the file; `truncated` says so, and ticks only count when complete
(their /bt/status, written last, is in the file).

Frames come back by decoding the logged H.264 access units in order through
robots.video's one decode path, so every tick's frame is the pixels the tree saw. A log
whose video does not start on a keyframe, or cannot be decoded, is a LogError naming the
tick. Format 1.x logs (raw frames, a full status every tick) read as before."""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Callable, Optional

from mcap.decoder import DecoderFactory
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Attachment, Metadata, Schema
from mcap.data_stream import ReadDataStream
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from logs import messages as m
from robots.interfaces import FrameView
from logs.errors import LogError
from logs.logged_tick import LogInfo, LoggedTick
from logs.logged_video import VideoTrack, raw_frame
from logs.mcap_layout import FOOTER_LEN, MAGIC, Bounded, complete_prefix, walk_records



# What a replay reads: what the tree saw, what it did (the rest is for people).
REPLAY_TOPICS = [m.IMAGE, m.NAVDATA, m.COBOT, m.CMD_VEL, m.BT_STATUS, m.CHART_STATUS, m.SAFE_LANDING]


class JsonDecoderFactory(DecoderFactory):
    """Decodes our JSON channels (message encoding "json") to dicts."""

    def decoder_for(self, message_encoding: str, schema: Optional[Schema]) -> Optional[Callable[[bytes], Any]]:
        return json.loads if message_encoding == "json" else None


def decoder_factories() -> list[DecoderFactory]:
    """Fresh factories, one set per file."""
    return [ProtobufDecoderFactory(), JsonDecoderFactory()]


def _describe(exc: BaseException) -> str:
    text = str(exc).strip().rstrip(".") or type(exc).__name__
    return text.splitlines()[0]


class McapLog:
    """One open log file. Use as a context manager, or call `close()`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise LogError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise LogError(f"{self.path}: is a directory, expected an .mcap file")
        self.size = self.path.stat().st_size
        self._handles: list[Any] = []
        with open(self.path, "rb") as handle:
            if handle.read(8) != MAGIC:
                raise LogError(f"{self.path}: not an MCAP file (bad magic)")
        self.summary = None
        self.indexed = False
        self.truncated = False
        self.end = self.size
        self._summary_start = 0
        closed = self._check_end()
        try:
            self.summary = make_reader(self._seek0(), validate_crcs=True).get_summary()
            self.indexed = self.summary is not None
        except Exception:   # noqa: BLE001 - no readable footer: see whether it was cut short
            self.summary = None
        if not self.indexed:
            self.end, footer = complete_prefix(self.path)
            if closed and not footer:
                raise LogError(f"{self.path}: the log is damaged: its records do not lead up to its footer")
            # Cut short, unless the footer is followed by the end magic (a footer without a
            # summary, not what we write: stream it all).
            self.truncated = not (footer and closed)
            if not self.truncated:
                self.end = self.size
        self.incomplete_ticks = 0

    def _check_end(self) -> bool:
        """True when the file ends as a closed MCAP does (footer, then the end magic), with
        the summary's CRC checked: mcap's reader trusts the summary without it, and a bad
        chunk index or statistics record would be read as if the log said so. False when
        neither is there (cut short, for the salvage to handle)."""
        if self.size < len(MAGIC) + FOOTER_LEN + len(MAGIC):
            return False
        footer_at = self.size - FOOTER_LEN - len(MAGIC)
        with open(self.path, "rb") as f:
            f.seek(footer_at)
            tail = f.read(FOOTER_LEN + len(MAGIC))
            opcode, length, summary_start, _offsets, crc = struct.unpack_from("<BQQQI", tail)
            footer = opcode == Opcode.FOOTER and length == FOOTER_LEN - 9
            closed = tail[-len(MAGIC):] == MAGIC
            if not footer and not closed:
                return False
            if not (footer and closed):
                raise LogError(f"{self.path}: the log is damaged: {'its end magic' if footer else 'its footer'} "
                               "is not what MCAP writes there")
            start = summary_start or footer_at
            if not len(MAGIC) <= start <= footer_at:
                raise LogError(f"{self.path}: the log is damaged: its footer points outside the file")
            if crc != 0:
                f.seek(start)
                if zlib.crc32(f.read(footer_at + FOOTER_LEN - 4 - start)) != crc:
                    raise LogError(f"{self.path}: the log is damaged: its summary fails its CRC check")
        self._summary_start = summary_start
        return True

    def check_data_crc(self) -> None:
        """The data section's CRC (in its DataEnd record), over everything before it: what
        lies outside chunks and attachments (the header, metadata, record framing) has no
        CRC of its own. Reads the whole file, so `info()` does it; a replay, which checks
        every chunk and attachment it reads, does not."""
        end_at = self._summary_start - 13           # DataEnd: opcode, length 4, crc
        if not self.indexed or end_at < len(MAGIC):
            return
        with open(self.path, "rb") as f:
            f.seek(end_at)
            opcode, length, expected = struct.unpack("<BQI", f.read(13))
            if opcode != Opcode.DATA_END or length != 4:
                raise LogError(f"{self.path}: the log is damaged: its data section does not end where its "
                               "footer says")
            if expected == 0:
                return
            f.seek(0)
            crc, left = 0, end_at
            while left > 0:
                block = f.read(min(left, 1 << 20))
                if not block:
                    break
                crc, left = zlib.crc32(block, crc), left - len(block)
        if crc != expected:
            raise LogError(f"{self.path}: the log is damaged: its data section fails its CRC check")

    def _seek0(self) -> Any:
        """A new handle at the start: every query reads on its own, so two can interleave."""
        handle = open(self.path, "rb")
        self._handles.append(handle)
        return handle

    def close(self) -> None:
        for handle in self._handles:
            handle.close()
        self._handles.clear()

    def __enter__(self) -> "McapLog":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # Records ------------------------------------------------------------------------------
    def _stream(self) -> Any:
        return Bounded(self._seek0(), self.end) if self.truncated else self._seek0()

    def _damaged(self, exc: BaseException) -> LogError:
        return LogError(f"{self.path}: the log is damaged and was not read ({_describe(exc)})")

    def _decoded(self, topics: list[str] | None = None) -> Iterator[tuple[Any, Any, Any]]:
        """(channel, message, decoded) in file order, which is log-time order: the recorder
        writes ticks in clock order (and the heap merge of log_time_order costs ~10 %)."""
        try:
            if self.indexed:
                reader = make_reader(self._seek0(), validate_crcs=True, decoder_factories=decoder_factories())
                for _schema, channel, message, decoded in reader.iter_decoded_messages(topics, log_time_order=False):
                    yield channel, message, decoded
            else:
                reader = NonSeekingReader(self._stream(), validate_crcs=True, decoder_factories=decoder_factories())
                try:
                    for _schema, channel, message, decoded in reader.iter_decoded_messages(topics,
                                                                                           log_time_order=False):
                        yield channel, message, decoded
                except EndOfFile:
                    pass     # the end of the complete part of a truncated file
        except LogError:
            raise
        except (McapError, ValueError, struct.error, MemoryError, Exception) as exc:  # noqa: BLE001
            # CRCValidationError is a ValueError; zstd errors and cut records land here too.
            raise self._damaged(exc) from None

    def _records(self) -> Iterator[Any]:
        """Top-level records (chunks not opened) of the data section."""
        reader = StreamReader(self._stream(), emit_chunks=True, validate_crcs=False)
        try:
            yield from reader.records
        except EndOfFile:
            return
        except Exception as exc:   # noqa: BLE001
            raise self._damaged(exc) from None

    def _frame_view(self) -> FrameView:
        """The `frame_view` of the run metadata: the identity when absent (the simulator)."""
        text = self.metadata().get("cosearch.run", {}).get("frame_view")
        if text is None:
            return FrameView()
        try:
            data = json.loads(text)
            crop, size, rotation = data["crop"], data["size"], int(data.get("rotation_deg", 0))
            if rotation not in (0, 90, 180, 270):
                raise ValueError(f"rotation_deg {rotation}")
            return FrameView(None if crop is None else tuple(int(v) for v in crop),
                             None if size is None else tuple(int(v) for v in size), rotation)
        except (ValueError, KeyError, TypeError) as exc:
            raise LogError(f"{self.path}: cosearch.run frame_view is not a crop, turn and size "
                           f"({_describe(exc)})") from None

    def access_units(self) -> Iterator[tuple[int, bytes]]:
        """(log_time, Annex-B bytes) of every H.264 access unit on /camera/image, in order."""
        for _channel, message, decoded in self._decoded([m.IMAGE]):
            if hasattr(decoded, "format"):
                yield message.log_time, bytes(decoded.data)

    def metadata(self) -> dict[str, dict[str, str]]:
        """name -> fields of every metadata record (a later record of a name wins)."""
        out: dict[str, dict[str, str]] = {}
        try:
            if self.indexed:
                for record in make_reader(self._seek0()).iter_metadata():
                    out[record.name] = dict(record.metadata)
                return out
        except Exception as exc:   # noqa: BLE001
            raise self._damaged(exc) from None
        for record in self._records():
            if isinstance(record, Metadata):
                out[record.name] = dict(record.metadata)
        return out

    def attachments(self) -> dict[str, bytes]:
        """name -> content, every attachment's CRC checked (mcap's reader skips the CRC, so
        the records are read here)."""
        out: dict[str, bytes] = {}
        reached_end = False
        found: set[int] = set()
        with open(self.path, "rb") as f:
            for offset, opcode, length in walk_records(self.path):
                if opcode == Opcode.DATA_END:
                    reached_end = True
                    break
                if opcode != Opcode.ATTACHMENT:
                    continue
                found.add(offset)
                f.seek(offset + 9)
                body = f.read(length)
                try:
                    record = Attachment.read(ReadDataStream(io.BytesIO(body)))
                except Exception as exc:   # noqa: BLE001
                    raise self._damaged(exc) from None
                (crc,) = struct.unpack_from("<I", body, length - 4)
                if crc != 0 and crc != zlib.crc32(body[:-4]):
                    raise LogError(f"{self.path}: the log is damaged: attachment {record.name!r} fails its CRC check")
                out[record.name] = bytes(record.data)
        if not reached_end and not self.truncated:
            raise LogError(f"{self.path}: the log is damaged: its records do not lead up to the end of its data")
        for index in self.summary.attachment_indexes if self.indexed and self.summary is not None else ():
            if index.offset not in found:     # the (CRC-checked) index knows it: its record is damaged
                raise LogError(f"{self.path}: the log is damaged: attachment {index.name!r} is not where its "
                               "index says")
        return out

    # Ticks --------------------------------------------------------------------------------
    def ticks(self, topics: list[str] | None = None) -> Iterator[LoggedTick]:
        """Every complete tick, in order. Raises LogError on a damaged chunk or video that
        cannot be decoded.

        topics: decode only these (REPLAY_TOPICS is what a replay needs); None for all.
        Frames are decoded when /camera/image is among them."""
        group: list[tuple[str, Any, Any]] = []
        stamp: int | None = None
        self.incomplete_ticks = 0
        self._video = VideoTrack(self._frame_view())
        self._want_video = topics is None or m.IMAGE in topics
        self._status = m.TreeStatusTracker()
        self._tree_status: m.TreeStatus | None = None
        if topics is not None and m.SAFE_LANDING not in topics:   # a landing tick is complete without /bt/status
            topics = [*topics, m.SAFE_LANDING]
        for channel, message, decoded in self._decoded(topics):
            if stamp is not None and message.log_time != stamp:
                tick = self._assemble(stamp, group)
                if tick is not None:
                    yield tick
                group = []
            stamp = message.log_time
            group.append((channel.topic, decoded, message))
        if group and stamp is not None:
            tick = self._assemble(stamp, group)
            if tick is not None:
                yield tick

    def _assemble(self, stamp: int, group: list[tuple[str, Any, Any]]) -> LoggedTick | None:
        try:
            return self._tick(stamp, group)
        except LogError as exc:
            raise LogError(f"{self.path}: {exc}") from None
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            raise LogError(f"{self.path}: the messages logged at {stamp} ns are not a cosearch tick "
                           f"({type(exc).__name__}: {_describe(exc)})") from None

    def _tick(self, stamp: int, group: list[tuple[str, Any, Any]]) -> LoggedTick | None:
        by_topic: dict[str, Any] = {}
        events = []
        raw = None
        for topic, decoded, _message in group:
            if topic == m.LOG:
                events.append((int(decoded.level), decoded.name, decoded.message))
            elif topic == m.IMAGE and not hasattr(decoded, "format"):
                raw = decoded                  # a format 1.x RawImage
            else:
                by_topic[topic] = decoded
        landing = by_topic.get(m.SAFE_LANDING) if m.BT_STATUS not in by_topic else None
        needed = (m.CMD_VEL, m.NAVDATA, m.COBOT)
        if any(t not in by_topic for t in needed) or (m.BT_STATUS not in by_topic and landing is None) or (
                landing is not None and self._tree_status is None):
            # Only the last tick of a cut file can lack its status; count, do not guess.
            self.incomplete_ticks += 1
            return None
        nav = by_topic[m.NAVDATA]
        index = int((landing or by_topic[m.BT_STATUS])["tick"])
        frame_state = nav["frame"]
        units = tuple(bytes(d.data) for topic, d, _ in group if topic == m.IMAGE and hasattr(d, "format"))
        frame = None
        if raw is not None:                    # format 1.x: the raw frame itself
            frame = raw_frame(raw)
        elif self._want_video and frame_state == m.FRAME_LOGGED and not units:
            raise LogError(f"tick {index} (t = {stamp * 1e-9:.3f} s): its navdata says a frame arrived but "
                           f"{m.IMAGE} holds no access unit for it")
        elif self._want_video and (units or (frame_state == m.FRAME_REPEATED and self._video.started)):
            frame = self._video.frame(index, stamp, units, frame_state)
        command, source = m.parse_command(by_topic[m.CMD_VEL])
        det = by_topic.get(m.DETECTIONS)
        truth = by_topic.get(m.TRUTH)
        if landing is None:
            self._tree_status = self._status.update(by_topic[m.BT_STATUS])
        return LoggedTick(
            index=index, stamp_ns=stamp, frame=frame, frame_state=frame_state,
            frame_stamp_ns=int(nav["frame_stamp_ns"]), navdata=m.parse_navdata(nav),
            cobot_status=m.parse_cobot(by_topic[m.COBOT]), command=command, source=source,
            tree_status=self._tree_status, phase="landing" if landing is not None else "tree",
            landing_reason=str(landing["reason"]) if landing is not None else "",
            detections=m.parse_detections(det) if det is not None else {},
            looked=m.detections_looked(det) if det is not None else False,
            truth=m.parse_truth(truth) if truth is not None else None, events=tuple(events),
            link=m.parse_link(nav), video=units, chart_transitions=m.parse_chart_transitions(by_topic.get(m.CHART_STATUS)))

    # Summary ------------------------------------------------------------------------------
    def info(self) -> LogInfo:
        """Counts from the summary when the file is indexed; a full pass (which also checks
        every chunk's CRC) when it was cut short."""
        self.check_data_crc()
        meta = self.metadata()
        attachments = sorted(self.attachments())
        topics: dict[str, int] = {}
        schemas: dict[str, str] = {}
        notes: list[str] = []
        start = end = None
        ticks = landing = 0
        if self.indexed and self.summary is not None and self.summary.statistics is not None:
            stats = self.summary.statistics
            for cid, count in stats.channel_message_counts.items():
                channel = self.summary.channels.get(cid)
                if channel is None:
                    raise LogError(f"{self.path}: the log is damaged: its statistics count channel {cid}, which "
                                   "its summary does not define")
                topics[channel.topic] = count
                schema = self.summary.schemas.get(channel.schema_id)
                schemas[channel.topic] = schema.name if schema else ""
            ticks, landing = topics.get(m.BT_STATUS, 0), topics.get(m.SAFE_LANDING, 0)
            start, end = (stats.message_start_time, stats.message_end_time) if stats.message_count else (None, None)
        else:
            for t in self.ticks():
                if t.phase == "landing":
                    landing += 1
                else:
                    ticks += 1
                start = t.stamp_ns if start is None else start
                end = t.stamp_ns
            topics, schemas = self._count_topics()
            if self.truncated:
                notes.append(f"cut short at byte {self.end} of {self.size}: {ticks} complete ticks survived")
        run = meta.get("cosearch.run", {})
        version = run.get("format_version")
        if version is not None and version.split(".")[0] != m.FORMAT_VERSION.split(".")[0]:
            notes.append(f"written in log format {version} by cosearch {run.get('cosearch_version', '?')}; "
                         f"this version reads format {m.FORMAT_VERSION}")
        result = None
        if "cosearch.result" in meta:
            result = {k: _json_or_text(v) for k, v in meta["cosearch.result"].items()}
        return LogInfo(path=str(self.path), size_bytes=self.size, indexed=self.indexed, truncated=self.truncated,
                       ticks=ticks, start_ns=start, end_ns=end, topics=dict(sorted(topics.items())),
                       schemas=dict(sorted(schemas.items())), metadata=meta, attachments=attachments, result=result,
                       replayable=run.get("replayable", "true") == "true", incomplete_ticks=self.incomplete_ticks,
                       notes=notes, landing_ticks=landing)

    def _count_topics(self) -> tuple[dict[str, int], dict[str, str]]:
        topics: dict[str, int] = {}
        schemas: dict[str, str] = {}
        reader = NonSeekingReader(self._stream(), validate_crcs=True)
        try:
            for schema, channel, _message in reader.iter_messages(log_time_order=False):
                topics[channel.topic] = topics.get(channel.topic, 0) + 1
                schemas[channel.topic] = schema.name if schema is not None else ""
        except EndOfFile:
            pass
        except Exception as exc:   # noqa: BLE001
            raise self._damaged(exc) from None
        return topics, schemas

    def verify(self) -> None:
        """Read every record with every CRC (chunks, data section, attachments): LogError if
        any fails. The indexed tick reader checks chunk CRCs only; this is the full check."""
        try:
            reader = StreamReader(self._stream(), validate_crcs=True)
            for _ in reader.records:
                pass
        except EndOfFile:
            if not self.truncated:
                raise LogError(f"{self.path}: the log is damaged: it ends before its footer") from None
        except Exception as exc:   # noqa: BLE001
            raise self._damaged(exc) from None
        self.attachments()


def _json_or_text(value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        return value


# Functions over a path -------------------------------------------------------------------
def read_ticks(path: str | Path, topics: list[str] | None = None) -> Iterator[LoggedTick]:
    """Every complete tick of a log, in order."""
    with McapLog(path) as log:
        yield from log.ticks(topics)


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with McapLog(path) as log:
        return log.metadata()


def read_attachments(path: str | Path) -> dict[str, bytes]:
    with McapLog(path) as log:
        return log.attachments()


def log_info(path: str | Path) -> LogInfo:
    with McapLog(path) as log:
        return log.info()


def verify(path: str | Path) -> None:
    with McapLog(path) as log:
        log.verify()
