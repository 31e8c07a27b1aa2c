"""Ryze/DJI Tello EDU over its SDK 3.0 text protocol, as a `Drone`.

The protocol (Tello SDK 3.0 User Guide):
- commands: UTF-8 text datagrams to the drone's UDP 8889, answered `ok`, `error ...` or a
  value from the same port. `command` enters SDK mode; `takeoff` and `land` are answered
  when the manoeuvre has finished; `rc a b c d` (stick values -100..100: a roll right,
  b pitch forward, c throttle up, d yaw clockwise) gets no answer and is held by the
  firmware until the next one. Without any command for 15 s the drone lands by itself.
- state: after `command` the drone sends `key:value;...;\\r\\n` strings to our UDP 8890.
- video: after `streamon`, raw Annex-B H.264 to our UDP 11111 in datagrams of at most
  1460 bytes; the last datagram of a frame is shorter (DJI's own sample client relies on
  this). `downvision 1` switches the stream to the bottom camera (EDU / TT only).

Why not djitellopy: djitellopy 2.5 depends on opencv-python, which clashes with the
opencv-python-headless we install; tellopy speaks the app's binary protocol, not the SDK.
The SDK is four text commands and a state string, so this module is a small client of our
own, tested against a loopback emulator that speaks the same bytes (tests/emulators/tello.py).

Nothing is sent anywhere until `connect()`, and only to the host the user gave.

Frames and units on the way in (what the SDK leaves unsaid is stated as an assumption):
- h, tof: cm. NavData.altitude_m is the time-of-flight distance to the surface below (what
  the ARDrone's ultrasound gives); `h` (height above the take-off point) stands in when the
  ToF reading is out of range.
- vgx, vgy: dm/s in the frame the IMU set at power-on: x along the heading at yaw 0, y to
  its right (north-east-down style, like the app protocol's north/east speeds). Rotated by
  the yaw into body (forward, left).
- pitch, roll, yaw: degrees, aircraft convention (pitch nose-up positive, roll right-down
  positive, yaw clockwise positive). NavData.attitude is FLU (REP 103): roll right-down
  positive, pitch nose-down positive, yaw counter-clockwise positive, in rad.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from urllib.parse import parse_qsl, urlsplit

import numpy as np

from control.command import VelocityCommand
from robots.clock import WallClock
from robots.interfaces import AccessUnit, Drone, FlightState, FrameView, LinkStatus, NavData, Observation
from robots.profiles import PlatformProfile, load_profile
from robots.video import H264Decoder, RateLimitedLog, apply_view, is_self_contained_keyframe

log = logging.getLogger(__name__)

DEFAULT_COMMAND_PORT = 8889
DEFAULT_STATE_PORT = 8890
DEFAULT_VIDEO_PORT = 11111
VIDEO_DATAGRAM_BYTES = 1460       # the Tello's video datagram size; a shorter one ends a frame
MAX_TOF_CM = 1000                 # SDK: `tof?` reads 30..1000 cm; larger values are out of range
RC_LIMIT = 100


# The state string ------------------------------------------------------------------------
class TelloStateError(ValueError):
    """A state datagram that is not a well-formed SDK 3.0 state string."""


@dataclass(frozen=True)
class TelloState:
    """Every field of the SDK 3.0 state string, in the SDK's own units.

    mid: mission pad id (-2 detection off, -1 none seen); x, y, z: cm from the pad
    (-200 off, -100 none seen); mpry: the pad's (pitch, roll, yaw) in degrees;
    pitch, roll, yaw: attitude in degrees; vgx, vgy, vgz: speed in dm/s; templ, temph:
    lowest and highest board temperature in deg C; tof: time-of-flight distance to the
    surface below in cm; h: height above the take-off point in cm; bat: battery %;
    baro: barometric altitude (m); time: motor-on time in s; agx, agy, agz: acceleration
    in 0.001 g."""

    mid: int
    x: int
    y: int
    z: int
    mpry: tuple[int, int, int]
    pitch: int
    roll: int
    yaw: int
    vgx: int
    vgy: int
    vgz: int
    templ: int
    temph: int
    tof: int
    h: int
    bat: int
    baro: float
    time: int
    agx: float
    agy: float
    agz: float


_STATE_FIELDS = tuple(f.name for f in fields(TelloState))
_FLOAT_FIELDS = {"baro", "agx", "agy", "agz"}


def _number(key: str, text: str, kind: type) -> int | float:
    try:
        value = kind(text)
    except ValueError:
        noun = "a number" if kind is float else "an integer"
        raise TelloStateError(f"state field {key!r} is not {noun}: {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise TelloStateError(f"state field {key!r} is not finite: {text!r}")
    return value


def parse_state(data: bytes) -> TelloState:
    """Parse one state datagram (`mid:-2;x:-200;...;agz:-1001.00;\\r\\n`).

    Fields may come in any order and unknown keys are ignored (newer firmware may add some);
    a missing, repeated or non-numeric SDK 3.0 field raises TelloStateError naming it."""
    try:
        text = bytes(data).decode("ascii")
    except UnicodeDecodeError:
        raise TelloStateError("state datagram is not ASCII text") from None
    text = text.strip()
    if not text:
        raise TelloStateError("state datagram is empty")
    values: dict[str, str] = {}
    for item in text.split(";"):
        item = item.strip()
        if not item:
            continue   # the trailing ';'
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise TelloStateError(f"state item {item[:40]!r} is not key:value")
        if key in values:
            raise TelloStateError(f"state field {key!r} appears twice")
        values[key] = value.strip()
    missing = [key for key in _STATE_FIELDS if key not in values]
    if missing:
        raise TelloStateError(f"state string lacks field{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(missing)}")
    parsed: dict[str, object] = {}
    for key in _STATE_FIELDS:
        if key == "mpry":
            parts = values[key].split(",")
            if len(parts) != 3:
                raise TelloStateError(f"state field 'mpry' needs three integers, got {values[key]!r}")
            parsed[key] = tuple(int(_number("mpry", part.strip(), int)) for part in parts)
        else:
            parsed[key] = _number(key, values[key], float if key in _FLOAT_FIELDS else int)
    return TelloState(**parsed)


# Units and frames ------------------------------------------------------------------------
def body_velocity(state: TelloState) -> tuple[float, float]:
    """(forward, left) in m/s from vgx/vgy (dm/s, power-on frame x ahead, y right) and yaw."""
    psi = math.radians(state.yaw)          # clockwise from the power-on heading
    vx, vy = state.vgx * 0.1, state.vgy * 0.1
    forward = vx * math.cos(psi) + vy * math.sin(psi)
    left = vx * math.sin(psi) - vy * math.cos(psi)
    return forward, left


def altitude_m(state: TelloState) -> float:
    """Height above the surface below: the ToF reading, or `h` when it is out of range."""
    if 0 < state.tof <= MAX_TOF_CM:
        return state.tof * 0.01
    return max(0.0, state.h * 0.01)


def navdata_from_state(state: TelloState, flight_state: FlightState) -> NavData:
    """NavData (SI units, FLU attitude) from one state string."""
    attitude = (math.radians(state.roll), -math.radians(state.pitch), -math.radians(state.yaw))
    return NavData(altitude_m=altitude_m(state), battery_pct=float(state.bat), state=flight_state,
                   velocity=body_velocity(state), attitude=attitude)


def rc_command(command: VelocityCommand) -> str:
    """`rc a b c d` for a normalised command: a right, b forward, c up, d clockwise."""
    def stick(value: float) -> int:
        return max(-RC_LIMIT, min(RC_LIMIT, int(round(value * RC_LIMIT))))
    # VelocityCommand is FLU: vy left-positive and yaw_rate counter-clockwise-positive,
    # the opposite of the Tello's a (right) and d (clockwise).
    return (f"rc {stick(-command.vy)} {stick(command.vx)} {stick(command.vz)} "
            f"{stick(-command.yaw_rate)}")


# The bottom-camera picture -----------------------------------------------------------------
@dataclass(frozen=True)
class DownvisionLayout:
    """Where the bottom camera sits in the decoded `downvision 1` stream.

    Assumed from users' reports (DJITelloPy issues 140 and 213), not from a Ryze document:
    the decoded buffer is 320 wide x 720 high, the 320x240 bottom view fills its top rows
    and the rest is filler (green, all-zero YUV). Check one decoded buffer from your unit
    (`TelloDrone.last_buffer_shape`) and adjust these fields if it differs.

    `extract` crops the view, then its centre band to the output aspect (320x240 is 4:3,
    the frame contract 16:9: rows 30..210), and scales it to the output size, so pixels
    stay square and the intrinsics are the native ones times the scale (robots/platforms/
    tello.yaml)."""

    buffer_width: int = 320
    buffer_height: int = 720
    x: int = 0
    y: int = 0
    width: int = 320
    height: int = 240

    def crop_box(self, out_width: int, out_height: int) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) of the part of the buffer that becomes the output frame."""
        band = int(round(self.width * out_height / out_width))
        if band <= self.height:                  # wider output: keep full width, crop rows
            y0 = self.y + (self.height - band) // 2
            return self.x, y0, self.x + self.width, y0 + band
        cols = int(round(self.height * out_width / out_height))
        x0 = self.x + (self.width - cols) // 2
        return x0, self.y, x0 + cols, self.y + self.height

    def view(self, out_width: int, out_height: int) -> FrameView:
        """The crop and scale as a FrameView (what a log records, so a replay does the same)."""
        return FrameView(self.crop_box(out_width, out_height), (out_width, out_height))

    def extract(self, buffer: np.ndarray, out_width: int, out_height: int) -> np.ndarray | None:
        """The output frame from one decoded buffer; None if the buffer is too small."""
        return apply_view(self.view(out_width, out_height), buffer)


# The command link ----------------------------------------------------------------------------
@dataclass
class _Pending:
    """A command waiting for its answer (the SDK answers in order and without ids)."""

    text: str
    deadline: float                                   # time.monotonic()
    callback: Callable[[str | None], None] | None = None
    event: threading.Event | None = None
    response: str | None = None


class _FlightTracker:
    """The flight state the SDK does not report, inferred from what we asked and heard:
    takeoff/land answers move it; a landing we did not ask for (low battery, the 15 s
    rule) shows as the motor-on counter standing still with the ToF at its floor."""

    MOTOR_STILL_S = 2.5       # `time` counts whole seconds: allow more than two ticks
    ON_GROUND_TOF_CM = 20     # the ToF reads ~10 cm when landed

    def __init__(self) -> None:
        self.state = FlightState.LANDED
        self._motor_time: int | None = None
        self._motor_changed = 0.0

    def observe(self, state: TelloState, now: float) -> None:
        if self._motor_time != state.time:
            self._motor_time, self._motor_changed = state.time, now
        if self.state in (FlightState.FLYING, FlightState.LANDING) and self.motors_still(now) \
                and 0 < state.tof <= self.ON_GROUND_TOF_CM:
            log.info("Tello: landed (motors stopped, ToF %d cm)", state.tof)
            self.state = FlightState.LANDED

    def motors_still(self, now: float) -> bool:
        return self._motor_time is None or now - self._motor_changed >= self.MOTOR_STILL_S


# The drone -----------------------------------------------------------------------------------
class TelloDrone(Drone):
    """A Tello EDU flown over SDK 3.0, with its bottom camera as the frame source.

    host: the drone's address (the user's; there is no default). command_port is the
    drone's; state_port and video_port are ours, where the drone sends state and video.
    bind_host: the local address for those listeners; by default the address this machine
    uses to reach `host` (so we listen on that interface only); "0.0.0.0" for all.
    """

    def __init__(self, host: str, *, command_port: int = DEFAULT_COMMAND_PORT,
                 state_port: int = DEFAULT_STATE_PORT, video_port: int = DEFAULT_VIDEO_PORT,
                 clock: WallClock, profile: PlatformProfile | None = None,
                 bind_host: str | None = None, layout: DownvisionLayout = DownvisionLayout(),
                 response_timeout_s: float = 1.0, takeoff_timeout_s: float = 20.0,
                 land_timeout_s: float = 20.0, keepalive_s: float = 0.5,
                 command_timeout_s: float = 0.5) -> None:
        if not host:
            raise ValueError("TelloDrone needs the drone's host address")
        for name, port in (("command_port", command_port), ("state_port", state_port),
                           ("video_port", video_port)):
            if not isinstance(port, int) or not 0 < port < 65536:
                raise ValueError(f"{name} must be a port number 1..65535, got {port!r}")
        self.host = host
        self.command_port = command_port
        self.state_port = state_port
        self.video_port = video_port
        self.clock = clock
        self._profile = profile
        self.bind_host = bind_host
        self.layout = layout
        self.response_timeout_s = response_timeout_s
        self.takeoff_timeout_s = takeoff_timeout_s
        self.land_timeout_s = land_timeout_s
        self.keepalive_s = keepalive_s
        self.command_timeout_s = command_timeout_s
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._command_sock: socket.socket | None = None
        self._state_sock: socket.socket | None = None
        self._video_sock: socket.socket | None = None
        self._pending: deque[_Pending] = deque()
        self._flight = _FlightTracker()
        self._state: TelloState | None = None
        self._state_ns: int | None = None
        self._frame: np.ndarray | None = None
        self._frame_ns: int | None = None
        self._frame_seq = 0
        self._frame_read_seq = 0
        self._units: list[AccessUnit] = []     # received since the last read, as received
        self._command = VelocityCommand.hover()
        self._command_at = -math.inf              # time.monotonic() of the last send()
        self._rc_sent_at = -math.inf              # time.monotonic() of the last rc datagram
        self._land_attempts = 0
        self._bad_state = RateLimitedLog(log)
        self._bad_response = RateLimitedLog(log)
        self._bad_video = RateLimitedLog(log)
        self.last_buffer_shape: tuple[int, ...] | None = None
        self.state_packets = 0
        self.frames_decoded = 0
        self.rc_sent = 0

    # Properties --------------------------------------------------------------------------
    @property
    def profile(self) -> PlatformProfile:
        if self._profile is None:
            self._profile = load_profile("tello")
        return self._profile

    @property
    def connected(self) -> bool:
        return self._command_sock is not None

    @property
    def bad_state_packets(self) -> int:
        return self._bad_state.count

    @property
    def state(self) -> TelloState | None:
        """The latest well-formed state string."""
        with self._lock:
            return self._state

    # Drone interface -----------------------------------------------------------------------
    def connect(self, timeout_s: float = 5.0) -> None:
        """Enter SDK mode, select the bottom camera, start the stream, and return once both
        a state string and a video frame have arrived; ConnectionError (sockets closed)
        when any step fails within `timeout_s`."""
        if self.connected:
            return
        decoder = H264Decoder()
        deadline = time.monotonic() + timeout_s
        try:
            self._open_sockets()
            self._start_threads(decoder)
            if self._request("command", deadline, retry=True) != "ok":
                raise ConnectionError(f"Tello at {self.host}:{self.command_port} did not enter SDK "
                                      f"mode (`command` was not answered ok within {timeout_s:g} s)")
            answer = self._request("downvision 1", deadline, retry=True)
            if answer != "ok":
                raise ConnectionError(f"Tello at {self.host} refused `downvision 1` ({answer or 'no answer'}): "
                                      f"the bottom camera needs a Tello EDU or TT with SDK 3.0")
            answer = self._request("streamon", deadline, retry=True)
            if answer != "ok":
                raise ConnectionError(f"Tello at {self.host} refused `streamon` ({answer or 'no answer'})")
            while self.state is None:
                if time.monotonic() >= deadline:
                    raise ConnectionError(f"no state string from the Tello at {self.host} on "
                                          f"UDP {self.state_port} within {timeout_s:g} s")
                time.sleep(0.02)
            while self.frames_decoded == 0:
                if time.monotonic() >= deadline:
                    raise ConnectionError(f"no video frame from the Tello at {self.host} on "
                                          f"UDP {self.video_port} within {timeout_s:g} s")
                time.sleep(0.02)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Stop the streams and threads and close the sockets; safe to call twice.

        A drone still flying gets one last `rc 0 0 0 0`: it hovers, and the firmware lands
        it 15 s after the last command (the runner lands before closing in any case)."""
        if self._command_sock is not None and self._flight.state == FlightState.FLYING:
            self._transmit("rc 0 0 0 0")
        self._stop.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(2.0)
        self._threads = []
        for name in ("_command_sock", "_state_sock", "_video_sock"):
            sock = getattr(self, name)
            if sock is not None:
                sock.close()
                setattr(self, name, None)
        with self._lock:
            for pending in self._pending:
                self._resolve(pending, None)
            self._pending.clear()

    def link(self) -> LinkStatus:
        now = self.clock.now_ns()
        with self._lock:
            nav = (now - self._state_ns) * 1e-9 if self._state_ns is not None else math.inf
            video = (now - self._frame_ns) * 1e-9 if self._frame_ns is not None else math.inf
        return LinkStatus(navdata_age_s=nav, video_age_s=video)

    def takeoff(self) -> None:
        self._require_connection()
        with self._lock:
            if self._flight.state != FlightState.LANDED:
                return
            self._flight.state = FlightState.TAKING_OFF
            self._command = VelocityCommand.hover()
        self._request_async("takeoff", self.takeoff_timeout_s, self._takeoff_answered)

    def land(self) -> None:
        self._require_connection()
        with self._lock:
            if self._flight.state not in (FlightState.FLYING, FlightState.TAKING_OFF):
                return
            self._flight.state = FlightState.LANDING
            self._land_attempts = 1
        self._request_async("land", self.land_timeout_s, self._land_answered)

    def send(self, command: VelocityCommand) -> None:
        """Hold `command`; as `rc` at once while flying, and again by the keep-alive."""
        self._require_connection()
        with self._lock:
            self._command = command
            self._command_at = time.monotonic()
            flying = self._flight.state == FlightState.FLYING
        if flying:
            self._send_rc(command)

    def read(self) -> Observation:
        now = self.clock.now_ns()
        with self._lock:
            frame, stamp = None, now
            if self._frame_seq != self._frame_read_seq and self._frame is not None:
                frame, stamp = self._frame, self._frame_ns
                self._frame_read_seq = self._frame_seq
            video, self._units = tuple(self._units), []
            flight = self._flight.state
            state = self._state
        if state is None:
            navdata = NavData(altitude_m=0.0, battery_pct=0.0, state=flight)
        else:
            navdata = navdata_from_state(state, flight)
        return Observation(frame=frame, stamp_ns=stamp, navdata=navdata, video=video)

    def frame_view(self) -> FrameView:
        return self.layout.view(self.profile.camera.width, self.profile.camera.height)

    # Sockets and threads -------------------------------------------------------------------
    def _require_connection(self) -> None:
        if not self.connected:
            raise RuntimeError("TelloDrone is not connected: call connect() first")

    def _open_sockets(self) -> None:
        try:
            infos = socket.getaddrinfo(self.host, self.command_port, socket.AF_INET, socket.SOCK_DGRAM)
        except socket.gaierror as error:
            raise ConnectionError(f"cannot resolve Tello host {self.host!r}: {error}") from None
        address = infos[0][4]
        self._stop.clear()
        command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._command_sock = command
        # A connected UDP socket only receives the drone's answers, and tells us which local
        # address reaches the drone (no datagram is sent by connect()).
        command.connect(address)
        command.settimeout(0.05)
        local = self.bind_host if self.bind_host is not None else command.getsockname()[0]
        self._state_sock = self._listener(local, self.state_port, "state")
        self._video_sock = self._listener(local, self.video_port, "video")
        self._video_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)

    @staticmethod
    def _listener(host: str, port: int, what: str) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as error:
            sock.close()
            raise ConnectionError(f"cannot listen for Tello {what} on {host}:{port}: {error}") from None
        sock.settimeout(0.2)
        return sock

    def _start_threads(self, decoder: H264Decoder) -> None:
        for target, name, args in ((self._command_loop, "tello-command", ()),
                                   (self._state_loop, "tello-state", ()),
                                   (self._video_loop, "tello-video", (decoder,))):
            thread = threading.Thread(target=target, name=name, args=args, daemon=True)
            self._threads.append(thread)
            thread.start()

    def _transmit(self, text: str) -> None:
        sock = self._command_sock
        if sock is None:
            return
        try:
            with self._send_lock:
                sock.send(text.encode("ascii"))
        except OSError as error:
            log.warning("Tello: sending %r failed: %s", text, error)

    def _send_rc(self, command: VelocityCommand) -> None:
        self._transmit(rc_command(command))
        self._rc_sent_at = time.monotonic()
        self.rc_sent += 1

    # Requests and answers ----------------------------------------------------------------
    def _request(self, text: str, deadline: float, *, retry: bool) -> str | None:
        """Send `text` and wait for its answer, resending every response_timeout_s until
        `deadline` (if `retry`); None when nothing came."""
        while True:
            pending = _Pending(text, min(deadline, time.monotonic() + self.response_timeout_s),
                               event=threading.Event())
            with self._lock:
                self._pending.append(pending)
            self._transmit(text)
            pending.event.wait(max(0.0, pending.deadline - time.monotonic()))
            with self._lock:
                if pending in self._pending:
                    self._pending.remove(pending)
            if pending.response is not None:
                return pending.response
            if not retry or time.monotonic() >= deadline:
                return None
            log.info("Tello: no answer to %r, sending it again", text)

    def _request_async(self, text: str, timeout_s: float, callback: Callable[[str | None], None]) -> None:
        with self._lock:
            self._pending.append(_Pending(text, time.monotonic() + timeout_s, callback=callback))
        self._transmit(text)

    @staticmethod
    def _resolve(pending: _Pending, response: str | None) -> None:
        pending.response = response
        if pending.event is not None:
            pending.event.set()

    def _answer(self, pending: _Pending, response: str | None) -> None:
        # Called without self._lock held: the callbacks take it themselves.
        self._resolve(pending, response)
        if pending.callback is not None:
            try:
                pending.callback(response)
            except Exception:
                log.exception("Tello: handling the answer to %r failed", pending.text)

    def _takeoff_answered(self, response: str | None) -> None:
        with self._lock:
            if self._flight.state != FlightState.TAKING_OFF:
                return       # a land() overtook the take-off
            if response == "ok":
                self._flight.state = FlightState.FLYING
                return
            airborne = not self._flight.motors_still(time.monotonic())
            self._flight.state = FlightState.FLYING if airborne and response is None else FlightState.LANDED
        log.warning("Tello: takeoff answered %r; now %s", response, self._flight.state.value)

    def _land_answered(self, response: str | None) -> None:
        with self._lock:
            if self._flight.state != FlightState.LANDING:
                return
            if response == "ok":
                self._flight.state = FlightState.LANDED
                return
            still = self._flight.motors_still(time.monotonic())
            if still:
                self._flight.state = FlightState.LANDED
                return
            attempts = self._land_attempts
            self._land_attempts += 1
        # Landing is the command that must get through: try again while the motors run.
        log.warning("Tello: land answered %r; sending land again (attempt %d)", response, attempts + 1)
        if attempts < 5:
            self._request_async("land", self.land_timeout_s, self._land_answered)

    def _command_loop(self) -> None:
        while not self._stop.is_set():
            sock = self._command_sock
            if sock is None:
                return
            try:
                data = sock.recv(2048)
            except socket.timeout:
                data = None
            except OSError:
                if self._stop.is_set():
                    return
                data = None
            if data is not None:
                self._on_response(data)
            self._expire_pending()
            self._keepalive()

    def _on_response(self, data: bytes) -> None:
        text = data.decode("utf-8", errors="replace").strip()
        with self._lock:
            pending = self._pending.popleft() if self._pending else None
        if pending is None:
            self._bad_response.warning("Tello: unexpected answer %r (no command waiting)", text[:60])
            return
        self._answer(pending, text)

    def _expire_pending(self) -> None:
        now = time.monotonic()
        with self._lock:
            expired = [p for p in self._pending if p.callback is not None and p.deadline <= now]
            for pending in expired:
                self._pending.remove(pending)
        for pending in expired:
            log.warning("Tello: no answer to %r", pending.text)
            self._answer(pending, None)

    def _keepalive(self) -> None:
        now = time.monotonic()
        with self._lock:
            if self._flight.state != FlightState.FLYING or now - self._rc_sent_at < self.keepalive_s:
                return
            # A caller that stopped sending gets hover, not its last command forever.
            fresh = now - self._command_at < self.command_timeout_s
            command = self._command if fresh else VelocityCommand.hover()
        self._send_rc(command)

    def _state_loop(self) -> None:
        while not self._stop.is_set():
            sock = self._state_sock
            if sock is None:
                return
            try:
                data = sock.recv(4096)
            except socket.timeout:
                continue
            except OSError:
                return
            try:
                state = parse_state(data)
            except TelloStateError as error:
                self._bad_state.warning("Tello: ignoring a malformed state datagram: %s", error)
                continue
            now_ns = self.clock.now_ns()
            with self._lock:
                self._state, self._state_ns = state, now_ns
                self._flight.observe(state, time.monotonic())
                self.state_packets += 1

    def _video_loop(self, decoder: H264Decoder) -> None:
        camera = self.profile.camera
        while not self._stop.is_set():
            sock = self._video_sock
            if sock is None:
                return
            try:
                data = sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            buffers = decoder.feed(data, end_of_frame=len(data) < VIDEO_DATAGRAM_BYTES)
            units = [AccessUnit(u, is_self_contained_keyframe(u)) for u in decoder.last_access_units]
            frames = []
            for buffer in buffers:
                self.last_buffer_shape = buffer.shape
                frame = self.layout.extract(buffer, camera.width, camera.height)
                if frame is None:
                    self._bad_video.warning("Tello: video buffer %s is smaller than the downvision "
                                            "layout; is downvision on?", buffer.shape)
                    continue
                frame.setflags(write=False)
                frames.append(frame)
            now_ns = self.clock.now_ns()
            with self._lock:     # the units and the frame they made arrive together
                self._units += units
                if frames:
                    self._frame, self._frame_ns = frames[-1], now_ns
                    self._frame_seq += 1
                    self.frames_decoded += len(frames)


# URLs ----------------------------------------------------------------------------------------
_URL_PORTS = ("command_port", "state_port", "video_port")


def from_url(url: str, clock: WallClock, *, profile: PlatformProfile | None = None) -> TelloDrone:
    """A TelloDrone from `tello://HOST[?command_port=N&state_port=N&video_port=N]`."""
    parts = urlsplit(url)
    if parts.scheme != "tello":
        raise ValueError(f"expected a tello://HOST URL, got scheme {parts.scheme or 'none'!r} in {url!r}")
    netloc = parts.netloc
    if "@" in netloc:
        raise ValueError(f"tello URL {url!r} has a user part; give only tello://HOST")
    if netloc.startswith("["):
        raise ValueError(f"tello URL {url!r} has an IPv6 host; the Tello speaks IPv4 only")
    if ":" in netloc:
        raise ValueError(f"tello URL {url!r} puts a port in the host part; give ports as query "
                         f"parameters, e.g. tello://HOST?command_port=8889")
    host = parts.hostname
    if not host:
        raise ValueError(f"tello URL {url!r} names no host; write tello://HOST with the drone's address")
    if parts.path not in ("", "/"):
        raise ValueError(f"tello URL {url!r} has a path {parts.path!r}; the form is "
                         f"tello://HOST[?command_port=N&state_port=N&video_port=N]")
    if parts.fragment:
        raise ValueError(f"tello URL {url!r} has a fragment #{parts.fragment}; remove it")
    ports: dict[str, int] = {}
    try:
        query = parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError:
        raise ValueError(f"tello URL {url!r} has a malformed query {parts.query!r}; "
                         f"use key=value pairs joined by &") from None
    for key, value in query:
        if key not in _URL_PORTS:
            raise ValueError(f"tello URL parameter {key!r} is unknown (expected "
                             f"{', '.join(_URL_PORTS)})")
        if key in ports:
            raise ValueError(f"tello URL parameter {key!r} is given twice")
        if not value.isdigit() or not 0 < int(value) < 65536:
            raise ValueError(f"tello URL parameter {key} must be a port number 1..65535, got {value!r}")
        ports[key] = int(value)
    return TelloDrone(host, clock=clock, profile=profile, **ports)
