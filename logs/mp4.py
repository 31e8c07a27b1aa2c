"""The camera as an MP4: with the detections drawn, encoded as H.264 (libx264) for
`cosearch run --video` (live, as the mission flies) and `cosearch log export --video` (from
a log); or, `remux_h264`, the logged H.264 access units as they are, put in an MP4 without
re-encoding (`cosearch log export --video --raw`: lossless, no detections drawn)."""

from __future__ import annotations

from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from perception.annotate import draw_detections
from perception.vision import Detections
from robots.video import H264Decoder, bgr_to_i420, is_self_contained_keyframe
from robots.errors import CosearchError


class VideoError(CosearchError):
    """The video cannot be written; the message is one sentence for the user."""


def check_video_path(path: Path, option: str = "--video") -> Path:
    if path.suffix.lower() != ".mp4":
        raise VideoError(f"{option} {path}: expected an .mp4 file name")
    if path.is_dir():
        raise VideoError(f"{option} {path}: is a directory, expected an .mp4 file name")
    return path


def remux_h264(units: Iterable[tuple[int, bytes]], path: str | Path) -> int:
    """Write access units ((stamp ns, Annex-B bytes), in order) into an MP4 at their own
    times, from the first keyframe on, without re-encoding; returns how many were written.
    (The first keyframe is decoded once, for the picture size the MP4 header needs.)"""
    path = check_video_path(Path(path))
    written = 0
    out = stream = None
    start = 0
    try:
        for stamp, data in units:
            if stream is None:
                if not is_self_contained_keyframe(data):
                    continue            # an MP4 must open on a keyframe
                first = H264Decoder().decode_access_unit(data)
                if not first:
                    continue
                path.parent.mkdir(parents=True, exist_ok=True)
                out = av.open(str(path), "w")
                stream = out.add_stream("h264", rate=30)
                stream.height, stream.width = first[0].shape[:2]
                stream.time_base = Fraction(1, 1_000_000)
                start = stamp
            packet = av.Packet(data)
            packet.stream = stream
            packet.pts = packet.dts = (stamp - start) // 1000
            packet.time_base = stream.time_base
            packet.is_keyframe = is_self_contained_keyframe(data)
            out.mux(packet)
            written += 1
    finally:
        if out is not None:
            out.close()
    return written


class AnnotatedVideo:
    """Frames in, annotated MP4 out: H.264 (libx264, High profile, yuv420p: what players and
    browsers play), with the detections drawn. A missing frame (dropped by the video link)
    repeats the last one, so the video runs at mission time. A frame of odd width or height
    gets its last column or row repeated (4:2:0 needs even sizes).

    One encoder thread and cosearch's own colour conversion (robots.video.bgr_to_i420, bit
    exact on every CPU path), so the same frames give the same bytes."""

    PRESET = "veryfast"      # a few hundred 640x360 frames/s on one core: cheap beside a mission's tick
    CRF = 20                 # constant quality; the overlays' thin lines stay sharp

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = check_video_path(Path(path))
        self.fps = fps
        self.frames = 0
        self._out: av.container.OutputContainer | None = None
        self._stream: av.video.stream.VideoStream | None = None
        self._last: np.ndarray | None = None

    def add(self, frame: np.ndarray | None, detections: Detections | None = None) -> None:
        if frame is not None:
            if frame.ndim == 2:
                frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
            found = [d for ds in (detections or {}).values() for d in ds]
            self._last = draw_detections(frame, found)
        if self._last is None:
            return          # nothing seen yet: the video starts at the first frame
        if self._stream is None:
            self._open(*self._last.shape[:2])
        h, w = self._last.shape[:2]
        even = np.pad(self._last, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge") if h % 2 or w % 2 else self._last
        picture = av.VideoFrame.from_ndarray(bgr_to_i420(np.ascontiguousarray(even)), format="yuv420p")
        picture.pts = self.frames
        for packet in self._stream.encode(picture):
            self._out.mux(packet)
        self.frames += 1

    def _open(self, height: int, width: int) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            out = av.open(str(self.path), "w", format="mp4", options={"movflags": "+faststart"})
        except (av.FFmpegError, OSError) as exc:
            raise VideoError(f"--video {self.path}: cannot write an MP4 there ({exc})") from None
        rate = Fraction(self.fps).limit_denominator(1001)
        stream = out.add_stream("libx264", rate=rate)
        stream.width, stream.height = width + width % 2, height + height % 2
        stream.pix_fmt = "yuv420p"
        stream.codec_context.time_base = 1 / rate
        stream.options = {"preset": self.PRESET, "crf": str(self.CRF), "profile": "high", "threads": "1",
                          "x264-params": "threads=1:lookahead-threads=1"}
        self._out, self._stream = out, stream

    def close(self) -> None:
        """Flush the encoder and finish the file (safe to call twice)."""
        out, stream = self._out, self._stream
        self._out = self._stream = None
        if out is None:
            return
        try:
            for packet in stream.encode(None):
                out.mux(packet)
        finally:
            out.close()

    def __enter__(self) -> "AnnotatedVideo":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class MissionVideo(AnnotatedVideo):
    """A runner observer: every tick's frame with what the tree's vision found in it."""

    def __call__(self, tick) -> None:
        obs = tick.observation
        vision = tick.context.vision
        found = vision.cached(obs.stamp_ns) if obs.frame is not None else None
        if found is None and obs.frame is not None:
            found = vision.detect(obs.frame, obs.stamp_ns)
        self.add(obs.frame, found)
