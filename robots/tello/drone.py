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
- vgx, vgy, pitch, roll, yaw and the bottom camera's orientation: the SDK leaves frame,
  sign and unit unsaid and users' reports disagree, so they are the profile's
  `conventions:` (robots/platforms/tello.yaml says which report each default follows;
  robots/conventions.py does the arithmetic). NavData is FLU (REP 103) in SI units.

Link rules from djitellopy (the reference client): the command socket is bound to local
port 8889, because the EDU answers only that port after power-on (DJITelloPy #163, #168);
answered commands are robots/tello/commands.py's; the state string is robots/tello/state.py's.

Whom we listen to: the command socket is connected to the drone's address, so only its
answers arrive; state and video come to listening sockets anyone can send to, so a datagram
from any IP but the drone's is dropped and counted (`link()`: navdata_foreign,
video_foreign), and so is a state string that does not parse (navdata_rejected). Forged or
stray telemetry never moves the navdata, the flight state or the link's freshness.

Link faults we repair:
- a lost `land`: its answer comes only once the drone is down, but the state stream shows
  within a second whether it began to descend; when it has not, the same `land` goes again
  (LAND_RESEND_S apart, at most LAND_RESENDS copies), answered as one command.
- a reboot: a Tello that restarts leaves SDK mode, streams nothing and ignores every command
  until `command`. When the state stream has been silent for SDK_REENTRY_SILENCE_S and no
  answered command is outstanding, `command` is sent (a drone already in SDK mode just
  answers `ok`; some clients send it as their keep-alive); at most one such probe per
  SDK_REENTRY_PERIOD_S, and none while an unanswered one may still be answered (~3 s);
  a stream that comes back after it is a restarted session (`link().session_restarts`), and
  `downvision 1` and `streamon` are sent again, which a reboot forgets too. A drone that
  does not come back is said so once (an error after SDK_GIVE_UP_S); the supervisor's
  link-loss rule then hovers, lands and ends the mission on the stale link.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections.abc import Callable

import numpy as np

from control.command import VelocityCommand
from robots.clock import WallClock
from robots.interfaces import AccessUnit, Drone, FlightState, FrameView, LinkReport, LinkStatus, NavData, Observation
from robots.conventions import Conventions
from robots.profiles import CameraIntrinsics, PlatformProfile, load_profile
from robots.tello.commands import CommandLink
from robots.tello.state import TelloState, TelloStateError, altitude_m, navdata_from_state, parse_state, rc_command
from robots.video import H264Decoder, RateLimitedLog, is_self_contained_keyframe

log = logging.getLogger("robots.tello")

DEFAULT_COMMAND_PORT = 8889
DEFAULT_STATE_PORT = 8890
DEFAULT_VIDEO_PORT = 11111
LOCAL_COMMAND_PORT = 8889         # djitellopy binds its command socket here (DJITelloPy #163, #168)
DOWNVISION_BUFFER = (720, 320)    # (height, width) of a decoded downvision buffer (DJITelloPy #140, #213)
VIDEO_DATAGRAM_BYTES = 1460       # the Tello's video datagram size; a shorter one ends a frame
LAND_RESEND_S = 0.8               # telemetry this long after `land` without descent: it was lost
LAND_RESENDS = 4                  # copies of one `land` at most (~4 s of trying, then the 20 s answer timeout)
SDK_REENTRY_SILENCE_S = 0.5       # 5 missed state strings; the supervisor hovers only after 1 s
SDK_REENTRY_PERIOD_S = 1.0        # between `command` probes while the drone stays silent
SDK_GIVE_UP_S = 5.0               # silent this long with probes failing: tell the user
STREAM_RESUME_S = 1.0             # a stream that returns within this of `command` had needed it
SESSION_POLL_S = 0.1


# The flight state ---------------------------------------------------------------------------
class _FlightTracker:
    """The flight state the SDK does not report, inferred from what we asked and heard:
    takeoff/land answers move it; a landing we did not ask for (low battery, the 15 s
    rule) shows as the motor-on counter standing still with the ToF at its floor.

    While landing it also tells whether the drone got our `land`: a drone that did descends
    at once, which the height shows long before the answer (sent once it is down) comes."""

    MOTOR_STILL_S = 2.5       # `time` counts whole seconds: allow more than two ticks
    ON_GROUND_TOF_CM = 20     # the ToF reads ~10 cm when landed
    DESCENT_CM = 8            # below the highest reading since `land`: more than the ToF's jitter

    def __init__(self) -> None:
        self.state = FlightState.LANDED
        self._motor_time: int | None = None
        self._motor_changed = 0.0
        self._last_state_at = -math.inf          # time.monotonic() of the latest state string
        self._land_sent_at = -math.inf           # ... of the latest `land` datagram
        self._land_peak_cm: float | None = None  # the highest reading since the first of them
        self.descent_seen = False

    def land_sent(self, now: float, *, first: bool) -> None:
        """A `land` datagram went at `now`; `first` for a new landing (forget the last one's)."""
        if first:
            self._land_peak_cm, self.descent_seen = None, False
        self._land_sent_at = now

    def land_unheard(self, after_s: float) -> bool:
        """Landing, with state strings covering `after_s` since the latest `land` and no
        descent in them: the drone did not get it (no telemetry, no verdict)."""
        return (self.state == FlightState.LANDING and not self.descent_seen
                and self._last_state_at - self._land_sent_at >= after_s)

    def observe(self, state: TelloState, now: float) -> None:
        self._last_state_at = now
        if self._motor_time != state.time:
            self._motor_time, self._motor_changed = state.time, now
        if self.state == FlightState.LANDING and not self.descent_seen:
            height_cm = altitude_m(state) * 100
            # The peak, not the height at `land`: a drone still climbing from its take-off
            # rises a little before it turns down.
            if self._land_peak_cm is None or height_cm > self._land_peak_cm:
                self._land_peak_cm = height_cm
            elif self._land_peak_cm - height_cm >= self.DESCENT_CM:
                self.descent_seen = True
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
    local_command_port: our end of the command link (8889 as djitellopy; 0 = any free port,
    for tests running several emulators at once).
    """

    def __init__(self, host: str, *, command_port: int = DEFAULT_COMMAND_PORT,
                 state_port: int = DEFAULT_STATE_PORT, video_port: int = DEFAULT_VIDEO_PORT,
                 clock: WallClock, profile: PlatformProfile | None = None,
                 bind_host: str | None = None, local_command_port: int = LOCAL_COMMAND_PORT,
                 response_timeout_s: float = 1.0, takeoff_timeout_s: float = 20.0,
                 land_timeout_s: float = 20.0, keepalive_s: float = 0.5,
                 command_timeout_s: float = 0.5) -> None:
        if not host:
            raise ValueError("TelloDrone needs the drone's host address")
        if not isinstance(local_command_port, int) or not 0 <= local_command_port < 65536:
            raise ValueError(f"local_command_port must be a port number 0..65535, got {local_command_port!r}")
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
        self.local_command_port = local_command_port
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
        self._commands = CommandLink(self._transmit, response_timeout_s)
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
        self._land_resends = 0                    # copies of the current landing's `land` sent
        self._drone_ip: str | None = None         # the host's IPv4 address, once resolved
        self._bad_state = RateLimitedLog(log)
        self._bad_video = RateLimitedLog(log)
        self._foreign_log = RateLimitedLog(log)
        self.last_buffer_shape: tuple[int, ...] | None = None
        self._decoder: H264Decoder | None = None
        self.state_packets = 0
        self.frames_decoded = 0
        self.rc_sent = 0
        self.state_foreign = 0                    # datagrams dropped for their sender
        self.video_foreign = 0
        self.session_restarts = 0                 # times SDK mode was entered again after a silence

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
        self._decoder = decoder
        deadline = time.monotonic() + timeout_s
        try:
            self._open_sockets()
            self._start_threads(decoder)
            started = time.monotonic()
            answer = self._commands.request("command", deadline, retry=True)
            if answer != "ok":
                raise ConnectionError(self._not_in_sdk_mode(answer, time.monotonic() - started))
            answer = self._commands.request("downvision 1", deadline, retry=True)
            if answer != "ok":
                raise ConnectionError(f"Tello at {self.host} refused `downvision 1` ({answer or 'no answer'}): "
                                      f"the bottom camera needs a Tello EDU or TT with SDK 3.0")
            answer = self._commands.request("streamon", deadline, retry=True)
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
            # Only now: before `command` the silence is expected, not a reboot.
            self._start_thread(self._session_loop, "tello-session")
        except BaseException:
            self.close()
            raise

    def _not_in_sdk_mode(self, answer: str | None, elapsed_s: float) -> str:
        """Why `command` did not put the drone in SDK mode: no answer in the time waited,
        our own datagram come back (the address is this machine's own command port), or
        the answer that came."""
        where = f"Tello at {self.host}:{self.command_port}"
        if answer is None:
            return (f"{where} did not enter SDK mode: `command` got no answer in {elapsed_s:.1f} s; is the drone on, "
                    f"and this machine on its Wi-Fi?")
        if answer == "command" and self._talks_to_itself():
            return (f"{where} is this program's own command socket (local UDP port {self.local_command_port}): "
                    f"`command` came back to it unanswered, so no Tello is there; give the drone's address "
                    f"(192.168.10.1 on its own Wi-Fi)")
        return f"{where} did not enter SDK mode: it answered `command` with {answer[:60]!r}, not ok"

    def _talks_to_itself(self) -> bool:
        """Whether the command socket is connected to its own address (a Tello URL naming
        this machine, with our end bound to the drone's port 8889)."""
        sock = self._command_sock
        try:
            return sock is not None and sock.getsockname() == sock.getpeername()
        except OSError:
            return False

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
        self._commands.close()

    def link(self) -> LinkStatus:
        now = self.clock.now_ns()
        with self._lock:
            nav = (now - self._state_ns) * 1e-9 if self._state_ns is not None else math.inf
            video = (now - self._frame_ns) * 1e-9 if self._frame_ns is not None else math.inf
            foreign = (self.state_foreign, self.video_foreign)
            restarts = self.session_restarts
        return LinkStatus(navdata_age_s=nav, video_age_s=video, navdata_foreign=foreign[0],
                          video_foreign=foreign[1], navdata_rejected=self.bad_state_packets,
                          session_restarts=restarts)

    def report(self, timeout_s: float = 2.0) -> LinkReport:
        """`sdk?` (the SDK version) and `wifi?` (the link's signal-to-noise ratio) as the
        drone answers them, and the counters."""
        self._require_connection()
        deadline = time.monotonic() + timeout_s
        sdk = self._commands.request("sdk?", deadline, retry=True)
        wifi = self._commands.request("wifi?", deadline, retry=True)
        decoder = self._decoder
        return LinkReport(firmware=f"SDK {sdk}" if sdk and sdk[:1].isdigit() else sdk,
                          link_quality=f"Wi-Fi SNR {wifi}" if wifi and wifi[:1].isdigit() else wifi,
                          navdata_packets=self.state_packets, navdata_rejected=self.bad_state_packets,
                          frames_decoded=self.frames_decoded,
                          decode_errors=decoder.errors if decoder is not None else 0)

    def takeoff(self) -> None:
        self._require_connection()
        with self._lock:
            if self._flight.state != FlightState.LANDED:
                return
            self._flight.state = FlightState.TAKING_OFF
            self._command = VelocityCommand.hover()
        self._commands.request_async("takeoff", self.takeoff_timeout_s, self._takeoff_answered)

    def land(self) -> None:
        self._require_connection()
        with self._lock:
            if self._flight.state not in (FlightState.FLYING, FlightState.TAKING_OFF):
                return
            self._flight.state = FlightState.LANDING
            self._flight.land_sent(time.monotonic(), first=True)
            self._land_attempts = 1
            self._land_resends = 0
        self._commands.request_async("land", self.land_timeout_s, self._land_answered)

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
            navdata = navdata_from_state(state, flight, self.profile.conventions)
        return Observation(frame=frame, stamp_ns=stamp, navdata=navdata, video=video)

    def frame_view(self) -> FrameView:
        camera = self.profile.camera
        height, width = self.last_buffer_shape[:2] if self.last_buffer_shape else DOWNVISION_BUFFER
        return self.profile.conventions.frame_view(width, height, camera.width, camera.height)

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
        self._drone_ip = address[0]
        self._stop.clear()
        command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._command_sock = command
        # djitellopy binds local port 8889: after power-on the EDU answers only that port, so
        # an ephemeral port gets no answers after a reconnect (DJITelloPy #163, #168).
        try:
            command.bind((self.bind_host or "", self.local_command_port))
        except OSError as error:
            raise ConnectionError(f"cannot bind the Tello command socket to local UDP port "
                                  f"{self.local_command_port}: {error} (is another Tello client "
                                  f"running?)") from None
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
        self._start_thread(self._command_loop, "tello-command")
        self._start_thread(self._state_loop, "tello-state")
        self._start_thread(lambda: self._video_loop(decoder), "tello-video")

    def _start_thread(self, target: Callable[[], None], name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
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

    # Answers to take-off and landing ---------------------------------------------------------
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
            now = time.monotonic()
            still = self._flight.motors_still(now)
            if still:
                self._flight.state = FlightState.LANDED
                return
            if response is not None and self._flight.descent_seen:
                # Landing already: this `error` most likely answers a copy of `land` that
                # arrived after the one it obeys. The telemetry shows it down (motors still).
                log.info("Tello: land answered %r while descending; waiting for the touchdown", response)
                return
            attempts = self._land_attempts
            self._land_attempts += 1
            if attempts < 5:
                self._flight.land_sent(now, first=False)
        # Landing is the command that must get through: try again while the motors run.
        log.warning("Tello: land answered %r; sending land again (attempt %d)", response, attempts + 1)
        if attempts < 5:
            self._commands.request_async("land", self.land_timeout_s, self._land_answered)

    def _resend_land(self) -> None:
        """Send `land` again when the telemetry says the drone did not get it (the answer
        would come only once it is down: too late to learn that it was lost)."""
        with self._lock:
            if self._land_resends >= LAND_RESENDS or not self._flight.land_unheard(LAND_RESEND_S):
                return
            self._land_resends += 1
            copy = self._land_resends
            self._flight.land_sent(time.monotonic(), first=False)
        if self._commands.retransmit("land"):
            log.warning("Tello: no descent %.1f s after `land`; sending it again (copy %d of %d)",
                        LAND_RESEND_S, copy, LAND_RESENDS)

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
                self._commands.on_response(data)
            self._commands.expire()
            self._keepalive()
            self._resend_land()

    def _keepalive(self) -> None:
        now = time.monotonic()
        with self._lock:
            if self._flight.state != FlightState.FLYING or now - self._rc_sent_at < self.keepalive_s:
                return
            # A caller that stopped sending gets hover, not its last command forever.
            fresh = now - self._command_at < self.command_timeout_s
            command = self._command if fresh else VelocityCommand.hover()
        self._send_rc(command)

    # SDK mode after a reboot ------------------------------------------------------------------
    def _session_loop(self) -> None:
        """Probe a silent drone with `command` (see the module docstring): a rebooted Tello
        sends nothing until it is back in SDK mode, and `command` is harmless to one that
        never left it."""
        last_probe = -math.inf
        failed = 0                 # probes this silence that did not bring the stream back
        said = False
        while not self._stop.wait(SESSION_POLL_S):
            silence = self.link().navdata_age_s
            if silence < SDK_REENTRY_SILENCE_S:
                failed, said = 0, False
                continue
            if failed and silence >= SDK_GIVE_UP_S and not said:
                said = True
                log.error("Tello: no state for %.0f s and `command` does not bring it back: the drone "
                          "is off, out of Wi-Fi range or not in SDK mode; still asking every few seconds "
                          "(the supervisor's link-loss rule lands and ends a mission meanwhile)", silence)
            now = time.monotonic()
            with self._lock:
                # A take-off or landing answer is still to come, and answers carry no ids: a
                # probe now would take it.
                manoeuvre = self._flight.state in (FlightState.TAKING_OFF, FlightState.LANDING)
            if manoeuvre or now - last_probe < SDK_REENTRY_PERIOD_S or not self._commands.idle:
                continue
            last_probe = now
            if self._reenter_sdk_mode(silence):
                failed = 0
            else:
                failed += 1

    def _reenter_sdk_mode(self, silence: float) -> bool:
        """`command`; True when the state stream came back after its `ok` (then the camera
        and the stream are selected again, as after power-on)."""
        packets = self.state_packets
        answer = self._commands.request("command", time.monotonic() + self.response_timeout_s, retry=False)
        if answer != "ok":
            return False
        # A drone in SDK mode all along (its stream lost on the way) answers too: only a
        # stream that comes back shows that `command` was what it needed.
        deadline = time.monotonic() + STREAM_RESUME_S
        while self.state_packets == packets:
            if time.monotonic() >= deadline or self._stop.wait(0.02):
                return False
        with self._lock:
            self.session_restarts += 1
        log.warning("Tello: the state stream stopped for %.1f s and came back on `command`: the drone "
                    "had left SDK mode (rebooted?); selecting the bottom camera and the stream again", silence)
        deadline = time.monotonic() + 3 * self.response_timeout_s
        for text in ("downvision 1", "streamon"):
            answer = self._commands.request(text, deadline, retry=True)
            if answer != "ok":
                log.error("Tello: `%s` after re-entering SDK mode was answered %r: no video until "
                          "it is accepted", text, answer)
        return True

    def _receive(self, socket_of: Callable[[], socket.socket | None], size: int,
                 handle: Callable[[bytes], None], stream: str) -> None:
        """A receiving thread's loop: hand each datagram from the drone to `handle` until
        stopped or the socket is closed (closing it is how `close` wakes a blocked recv).

        The Tello SDK 2.0 User Guide (Architecture) gives the sender of state and video by
        IP only ("Tello IP: 192.168.10.1 ->> PC/Mac/Mobile UDP Server: 0.0.0.0 UDP PORT:
        8890", and 11111 for video); the one port it fixes on the drone's side is 8889, for
        commands and their answers ("via the same port"), which the connected command socket
        enforces. So these are filtered by the drone's IP and not by a source port the guide
        does not promise (a firmware sending from another would lose its whole stream)."""
        while not self._stop.is_set():
            sock = socket_of()
            if sock is None:
                return
            try:
                data, source = sock.recvfrom(size)
            except socket.timeout:
                continue
            except OSError:
                return
            if source[0] != self._drone_ip:
                self._on_foreign(stream, source)
                continue
            handle(data)

    def _on_foreign(self, stream: str, source: tuple[str, int]) -> None:
        with self._lock:
            if stream == "state":
                self.state_foreign += 1
            else:
                self.video_foreign += 1
        self._foreign_log.warning("Tello: dropped a %s datagram from %s:%d, which is not the drone (%s)",
                                  stream, source[0], source[1], self._drone_ip)

    def _state_loop(self) -> None:
        self._receive(lambda: self._state_sock, 4096, self._on_state, "state")

    def _on_state(self, data: bytes) -> None:
        try:
            state = parse_state(data)
        except TelloStateError as error:
            self._bad_state.warning("Tello: ignoring a malformed state datagram: %s", error)
            return
        now_ns = self.clock.now_ns()
        with self._lock:
            self._state, self._state_ns = state, now_ns
            self._flight.observe(state, time.monotonic())
            self.state_packets += 1

    def _video_loop(self, decoder: H264Decoder) -> None:
        camera, conventions = self.profile.camera, self.profile.conventions    # once per thread
        self._receive(lambda: self._video_sock, 65536,
                      lambda data: self._on_video(decoder, camera, conventions, data), "video")

    def _on_video(self, decoder: H264Decoder, camera: CameraIntrinsics, conventions: Conventions, data: bytes) -> None:
        buffers = decoder.feed(data, end_of_frame=len(data) < VIDEO_DATAGRAM_BYTES)
        units = [AccessUnit(u, is_self_contained_keyframe(u)) for u in decoder.last_access_units]
        frames = []
        for buffer in buffers:
            self.last_buffer_shape = buffer.shape
            frame = conventions.frame(buffer, camera.width, camera.height)
            if frame is None:
                self._bad_video.warning("Tello: video buffer %s is smaller than the profile's "
                                        "conventions.camera_crop; is downvision on?", buffer.shape)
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
