"""H.264 video, the one way frames come from the camera: through PyAV (FFmpeg's libavcodec).

Both drones we fly stream H.264: the Tello EDU as raw Annex-B over UDP 11111, the
ARDrone 2.0 as PaVE-framed access units over TCP 5555, and the simulated camera ends in
the same kind of encoder. `H264Decoder` turns those bytes into BGR frames (simulation,
hardware and replay decode through it); `H264Encoder` turns frames (BGR, or planar I420 as
the simulated camera makes them) into Annex-B access units (the simulated camera and the test
emulators use it). Pure classes: no sockets, no threads.

Same bytes, same pixels: H.264 decoding is bit-exact by its standard, and the colour
conversion is `i420_to_bgr` (OpenCV's fixed-point BT.601 limited-range routine), never
swscale, whose output depends on the CPU features it picks at run time. The encoder is
single-threaded, so its bytes are a deterministic function of its input.
"""

from __future__ import annotations

import logging
import time
from fractions import Fraction

import av
import cv2
import numpy as np

from robots.interfaces import AccessUnit
from robots.profiles import CameraCodec

log = logging.getLogger(__name__)


def bgr_to_i420(frame: np.ndarray) -> np.ndarray:
    """BGR uint8 (h x w x 3) -> planar YUV 4:2:0 (3h/2 x w), BT.601 limited range."""
    return cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420)


# Rec. ITU-R BT.601, 8-bit limited range (Y 16..235, Cb/Cr 16..240), for BGR channel order:
# Y = 16 + (65.481 R + 128.553 G + 24.966 B) / 255, Cb = 128 + (-37.797 R - 74.203 G + 112 B) / 255,
# Cr = 128 + (112 R - 93.786 G - 18.214 B) / 255.
BT601_BGR_TO_YCBCR = np.array([[24.966, 128.553, 65.481, 16 * 255],
                               [112.0, -74.203, -37.797, 128 * 255],
                               [-18.214, -93.786, 112.0, 128 * 255]], np.float32) / 255


def bgr_to_i420_upscaled(frame: np.ndarray, scale: int) -> np.ndarray:
    """A BGR uint8 frame (h x w x 3) -> planar YUV 4:2:0 of the frame scaled up by `scale`
    (`i420_shape(h * scale, w * scale)`), BT.601 limited range as `bgr_to_i420`.

    What a camera whose sensor is `scale` times smaller than its stream sends: the colour
    conversion runs at the sensor's resolution (a quarter of the pixels for 2), the luma is
    scaled up bilinearly (the same pixel centres as `cv2.resize` of the BGR frame), and the
    chroma planes are the sensor's own chroma scaled to half the stream (for 2: the sensor's
    chroma as it is, where a BGR upscale followed by 2x2 chroma averaging would blur it)."""
    h, w = frame.shape[:2]
    height, width = h * scale, w * scale
    out = np.empty(i420_shape(height, width), np.uint8)
    ycbcr = cv2.transform(frame, BT601_BGR_TO_YCBCR)
    cv2.resize(cv2.extractChannel(ycbcr, 0), (width, height), dst=out[:height], interpolation=cv2.INTER_LINEAR)
    chroma = out[height:].reshape(2, height // 2, width // 2)
    for plane, channel in enumerate((1, 2)):
        c = cv2.extractChannel(ycbcr, channel)
        if c.shape == chroma.shape[1:]:
            chroma[plane] = c
        else:
            # Chroma smaller than the sensor (scale 1) averages; larger (scale > 2) interpolates.
            cv2.resize(c, (width // 2, height // 2), dst=chroma[plane],
                       interpolation=cv2.INTER_AREA if scale < 2 else cv2.INTER_LINEAR)
    return out


def i420_shape(height: int, width: int) -> tuple[int, int]:
    """The shape of one planar YUV 4:2:0 frame as OpenCV lays it out: Y (h x w), then U and
    V (each h/2 x w/2) packed row after row into h/2 more rows of width w."""
    return (height * 3 // 2, width)


def i420_to_bgr(planes: np.ndarray) -> np.ndarray:
    """Planar YUV 4:2:0 (3h/2 x w, Y then U then V), BT.601 limited range -> BGR uint8.

    The decode path's one colour conversion: OpenCV's integer routine (20-bit fixed-point
    coefficients), pinned by tests/test_video.py against its formula and a frame hash."""
    return cv2.cvtColor(planes, cv2.COLOR_YUV2BGR_I420)


class RateLimitedLog:
    """Warnings about bad input at most once per `period_s`, with a count of the ones held
    back, so a stream of garbage is visible in the log without flooding it."""

    def __init__(self, logger: logging.Logger, period_s: float = 5.0) -> None:
        self.logger = logger
        self.period_s = period_s
        self._last = -float("inf")
        self._held = 0
        self.count = 0

    def warning(self, message: str, *args: object) -> None:
        self.count += 1
        now = time.monotonic()
        if now - self._last < self.period_s:
            self._held += 1
            return
        if self._held:
            message += f" ({self._held} similar warnings suppressed)"
        self._held = 0
        self._last = now
        self.logger.warning(message, *args)


NAL_IDR, NAL_SPS, NAL_PPS = 5, 7, 8


def nal_unit_types(data: bytes) -> list[int]:
    """The nal_unit_type of every NAL unit in Annex-B bytes, in order (H.264 7.3.1)."""
    types = []
    start = data.find(b"\x00\x00\x01")
    while start >= 0 and start + 3 < len(data):
        types.append(data[start + 3] & 0x1F)
        start = data.find(b"\x00\x00\x01", start + 3)
    return types


def is_self_contained_keyframe(data: bytes) -> bool:
    """An IDR access unit that carries its own SPS and PPS: a decoder can start on it."""
    types = set(nal_unit_types(data))
    return {NAL_IDR, NAL_SPS, NAL_PPS} <= types


class H264Decoder:
    """Annex-B H.264 bytes in, BGR uint8 frames out; corrupt input is logged and skipped.

    Two ways in:
    - `feed(data, end_of_frame=...)` for a byte stream cut anywhere (UDP datagrams):
      FFmpeg's parser finds the access units. The parser only knows a frame is complete when
      the next one starts, which costs a frame period of latency, so a caller that knows a
      frame just ended (the Tello's short last datagram) says `end_of_frame=True`.
      `last_access_units` then holds the access units the parser cut, as received.
    - `decode_access_unit(data)` for bytes that are exactly one frame (ARDrone PaVE
      payloads, the simulated camera, replay).

    Decoding is single-threaded: FFmpeg's frame threading would hold back one frame per
    thread, and latency matters more than throughput here. Frames come out through
    `i420_to_bgr`, so the same bytes give the same pixels on every machine.
    """

    def __init__(self, log_period_s: float = 5.0) -> None:
        self._codec = self._new_codec()
        self.frames_decoded = 0
        self.errors = 0
        self.last_access_units: list[bytes] = []
        self._warn = RateLimitedLog(log, log_period_s)

    @staticmethod
    def _new_codec() -> av.CodecContext:
        codec = av.CodecContext.create("h264", "r")
        codec.thread_count = 1
        return codec

    def feed(self, data: bytes, *, end_of_frame: bool = False) -> list[np.ndarray]:
        """Decode whatever complete frames `data` (any slice of the stream) finishes."""
        frames: list[np.ndarray] = []
        self.last_access_units = []
        try:
            packets = list(self._codec.parse(bytes(data)))
            if end_of_frame:
                packets += self._codec.parse(None)   # flush: the frame ended with this chunk
        except av.FFmpegError as error:
            self._bad(f"H.264 parser rejected {len(data)} bytes: {error}")
            self._codec = self._new_codec()          # a confused parser is reset, not trusted
            return frames
        for packet in packets:
            self.last_access_units.append(bytes(packet))
            frames += self._decode(packet)
        return frames

    def decode_access_unit(self, data: bytes) -> list[np.ndarray]:
        """Decode bytes that hold exactly one access unit (one frame)."""
        if not data:
            return []
        return self._decode(av.Packet(bytes(data)))

    def flush(self) -> list[np.ndarray]:
        """Frames still held by the parser or the decoder (end of stream)."""
        frames: list[np.ndarray] = []
        try:
            for packet in self._codec.parse(None):
                frames += self._decode(packet)
        except av.FFmpegError as error:
            self._bad(f"H.264 parser flush failed: {error}")
        return frames

    def _decode(self, packet: av.Packet) -> list[np.ndarray]:
        try:
            frames = [_to_bgr(frame) for frame in self._codec.decode(packet)]
        except (av.FFmpegError, ValueError) as error:
            # Garbage, a lost datagram, or P-frames before the first keyframe: skip this
            # packet; the decoder resynchronises at the next keyframe.
            self._bad(f"H.264 decoder rejected a {packet.size}-byte packet: {error}")
            return []
        self.frames_decoded += len(frames)
        return frames

    def _bad(self, message: str) -> None:
        self.errors += 1
        self._warn.warning(message)


def _to_bgr(frame: av.VideoFrame) -> np.ndarray:
    if frame.format.name != "yuv420p":
        # Full-range (yuvj420p) or other layouts: swscale brings them to the one layout
        # the fixed conversion takes. Neither drone nor our encoder sends these.
        frame = frame.reformat(format="yuv420p")
    return i420_to_bgr(frame.to_ndarray())


class H264Encoder:
    """Frames in (BGR uint8 h x w x 3, or planar I420 uint8 of `i420_shape(h, w)`), Annex-B
    H.264 access units out (one per frame).

    Low latency as a drone streams: libx264 with `zerolatency` (no B-frames, no look-ahead,
    so every frame comes out as soon as it goes in), SPS/PPS repeated before every keyframe
    and a keyframe every `gop` frames, so a receiver that joins mid-stream (or loses a
    datagram) shows a picture again within `gop` frames. Rate control: constant quality
    (`crf`) unless `bitrate_kbps` is given, then average bitrate with a one-second VBV
    buffer, as a drone's firmware holds its link rate. One thread, always: the bytes are a
    deterministic function of the frames.

    One `av.VideoFrame` is reused for every frame: its planes are overwritten in place, which
    saves the allocation and the copy of `VideoFrame.from_ndarray`. This is safe because
    libx264 copies the picture into its own buffers before `encode` returns (no look-ahead,
    no frame threads), so the bytes equal those of a fresh frame each time (tests/test_video.py)."""

    def __init__(self, width: int, height: int, frame_rate: float = 30.0, *, gop: int = 15,
                 crf: int = 23, bitrate_kbps: float | None = None, profile: str = "baseline",
                 preset: str = "ultrafast") -> None:
        if width % 2 or height % 2 or width <= 0 or height <= 0:
            raise ValueError(f"H.264 (yuv420p) needs a positive even frame size, got {width}x{height}")
        if gop < 1:
            raise ValueError(f"gop must be at least 1 frame, got {gop}")
        self.width, self.height = width, height
        codec = av.CodecContext.create("libx264", "w")
        codec.width, codec.height = width, height
        codec.pix_fmt = "yuv420p"
        rate = Fraction(frame_rate).limit_denominator(1001)
        codec.time_base = 1 / rate
        codec.framerate = rate
        codec.gop_size = gop
        params = f"keyint={gop}:min-keyint={gop}:scenecut=0:threads=1:lookahead-threads=1"
        options = {"preset": preset, "tune": "zerolatency", "profile": profile, "threads": "1",
                   "repeat-headers": "1"}
        if bitrate_kbps is None:
            options["crf"] = str(crf)
        else:
            kbps = int(round(bitrate_kbps))
            codec.bit_rate = kbps * 1000
            params += f":bitrate={kbps}:vbv-maxrate={kbps}:vbv-bufsize={kbps}"
        options["x264-params"] = params
        codec.options = options
        self._codec = codec
        self._pts = 0
        self._picture: av.VideoFrame | None = None
        self._planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def for_camera(cls, width: int, height: int, frame_rate: float, codec: CameraCodec) -> "H264Encoder":
        """The encoder a platform profile's `camera.codec` describes."""
        return cls(width, height, frame_rate, gop=codec.keyframe_interval, bitrate_kbps=codec.bitrate_kbps,
                   profile=codec.profile, preset=codec.preset)

    def encode(self, frame: np.ndarray) -> bytes:
        """One BGR frame (height x width x 3, uint8) -> its Annex-B access unit."""
        return self.encode_access_unit(frame).data

    def encode_access_unit(self, frame: np.ndarray) -> AccessUnit:
        """One frame (BGR or planar I420) -> its access unit, with whether it is a keyframe."""
        h, w = self.height, self.width
        if frame.dtype != np.uint8 or frame.shape not in ((h, w, 3), i420_shape(h, w)):
            raise ValueError(f"expected a {h}x{w}x3 uint8 BGR frame or a {h * 3 // 2}x{w} uint8 I420 "
                             f"frame, got {frame.shape} {frame.dtype}")
        planes = bgr_to_i420(frame) if frame.ndim == 3 else frame
        picture = self._reused_picture()
        y, u, v = self._planes  # type: ignore[misc]
        y[...] = planes[:h]
        u[...] = planes[h:h + h // 4].reshape(u.shape)
        v[...] = planes[h + h // 4:].reshape(v.shape)
        picture.pts = self._pts
        self._pts += 1
        packets = self._codec.encode(picture)
        return AccessUnit(b"".join(bytes(packet) for packet in packets),
                          any(packet.is_keyframe for packet in packets))

    def _reused_picture(self) -> av.VideoFrame:
        if self._picture is None:
            self._picture = av.VideoFrame(self.width, self.height, "yuv420p")
            views = []
            for plane, (rows, cols) in zip(self._picture.planes, ((self.height, self.width),
                                                                  (self.height // 2, self.width // 2),
                                                                  (self.height // 2, self.width // 2))):
                # A plane's rows may be padded past its width (line_size >= width).
                views.append(np.frombuffer(plane, np.uint8).reshape(rows, plane.line_size)[:, :cols])
            self._planes = (views[0], views[1], views[2])
        return self._picture

    def flush(self) -> bytes:
        """Whatever the encoder still holds (nothing, with zerolatency)."""
        return b"".join(bytes(packet) for packet in self._codec.encode(None))
