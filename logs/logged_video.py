"""A log's camera, decoded tick by tick as the tree's decoder decoded it (format 2: the
H.264 access units through robots.video's one decode path), or a format 1.x raw frame."""

from __future__ import annotations

from typing import Any

import numpy as np

from logs import messages as m
from logs.errors import LogError
from robots.conventions import apply_view
from robots.interfaces import FrameView
from robots.video import H264Decoder, is_self_contained_keyframe

__all__ = ["VideoTrack", "raw_frame"]


class VideoTrack:
    """The log's H.264 stream decoded tick by tick, as the tree's decoder did."""

    def __init__(self, view: FrameView) -> None:
        self.view = view
        self.started = False
        self.keyframe_seen = False
        self._decoder: H264Decoder | None = None
        self._last: np.ndarray | None = None

    def frame(self, index: int, stamp: int, units: tuple[bytes, ...], state: str) -> np.ndarray | None:
        """The frame the tree saw on this tick, after feeding the decoder the tick's units.
        A hardware stream may bring units that decode to nothing (P-frames before the first
        keyframe, a damaged datagram): the live decoder skipped them, and so does this one,
        unless the tick says the tree saw a frame."""
        where = f"tick {index} (t = {stamp * 1e-9:.3f} s)"
        if not self.started:
            self._decoder = H264Decoder()
            self.started = True
        assert self._decoder is not None
        picture = None
        for unit in units:
            self.keyframe_seen = self.keyframe_seen or is_self_contained_keyframe(unit)
            decoded = self._decoder.decode_access_unit(unit)
            if decoded:
                picture = decoded[-1]
        if state == m.FRAME_DROPPED:
            return None
        if state == m.FRAME_REPEATED:
            return self._last
        if not self.keyframe_seen:
            raise LogError(f"{where}: the video starts without a keyframe (no access unit up to this tick is an "
                           "IDR with SPS/PPS), so its frames cannot be decoded; replay needs the log from a "
                           "keyframe on")
        frame = apply_view(self.view, picture) if picture is not None else None
        if frame is None:
            raise LogError(f"{where}: the {len(units[-1])}-byte H.264 access unit on {m.IMAGE} cannot be "
                           "decoded, so the frame the tree saw is lost")
        frame.setflags(write=False)
        self._last = frame
        return frame


def raw_frame(image: Any) -> np.ndarray:
    channels = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "mono8": 1}.get(image.encoding)
    if channels is None:
        raise LogError(f"unsupported image encoding {image.encoding!r} on {m.IMAGE}")
    data = np.frombuffer(image.data, np.uint8)
    if image.step != image.width * channels or data.size != image.height * image.step:
        raise LogError(f"{m.IMAGE}: image data does not match its {image.width}x{image.height} size")
    shape = (image.height, image.width) if channels == 1 else (image.height, image.width, channels)
    # Read-only, no copy (a copy costs ~0.1 ms a tick): nothing in the tree writes into its
    # frame, and one that did would fail loudly here rather than diverge silently.
    return data.reshape(shape)
