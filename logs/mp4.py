"""The camera as an MP4: with the detections drawn, for `cosearch run --video` (live, as
the mission flies) and `cosearch log export --video` (from a log); or, `remux_h264`, the
logged H.264 access units as they are, put in an MP4 without re-encoding
(`cosearch log export --video --raw`)."""

from __future__ import annotations

from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from perception.annotate import draw_detections
from perception.vision import Detections
from robots.video import H264Decoder, is_self_contained_keyframe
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
    """Frames in, annotated MP4 out. A missing frame (dropped by the video link)
    repeats the last one, so the video runs at mission time."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = check_video_path(Path(path))
        self.fps = fps
        self.frames = 0
        self._writer: cv2.VideoWriter | None = None
        self._last: np.ndarray | None = None

    def add(self, frame: np.ndarray | None, detections: Detections | None = None) -> None:
        if frame is not None:
            if frame.ndim == 2:
                frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
            found = [d for ds in (detections or {}).values() for d in ds]
            self._last = draw_detections(frame, found)
        if self._last is None:
            return          # nothing seen yet: the video starts at the first frame
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = self._last.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise VideoError(f"--video {self.path}: OpenCV cannot write an mp4v video there")
        self._writer.write(self._last)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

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
