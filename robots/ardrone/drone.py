"""`ARDroneDrone`: the Drone interface over the AR.Drone 2.0's own network protocol.

Three links, all to the address the user gives (nothing is sent anywhere by default):
- AT commands, UDP to port 5556. A sender thread repeats the current take-off/land state
  (AT*REF) and the latest progressive command (AT*PCMD) every 30 ms, as the SDK asks for
  smooth flight and as the drone's 2-second link-loss timer needs; `send()` also transmits
  at once so a tick's command is not held back for up to a period. When navdata shows the
  communication watchdog bit, the next datagram carries AT*COMWDG and the numbering goes
  on counting, as ARDroneLib's at_cmds does (firmware that does not take 1 as a reset
  would otherwise ignore every later command, the landing included).
- Flat trim: AT*FTRIM in 10 consecutive datagrams on the ground before the take-off
  (node-ar-drone's Client.ftrim repeats it 10 times; a single UDP datagram may be lost).
- Navdata, UDP port 5554: the client's 4-byte wake-up, then one packet per ~66 ms in
  navdata_demo mode (configured in `connect`, AT*CONFIG + AT*CTRL acknowledgement).
  Malformed packets are dropped with a logged warning, never raised.
- Control, TCP port 5559 (only for `report()`): AT*CTRL=4 makes the drone write its
  configuration there as `key = value` lines (ARDroneLib's ardrone_control_config);
  general:num_version_soft is the firmware version.
- Video, TCP port 5555: PaVE-framed H.264 from the camera chosen with
  video:video_channel (1, the bottom camera on 2.x firmware), decoded with PyAV, cropped to
  the PaVE display size, turned image-up-forward by the profile's
  conventions.camera_rotation_deg and scaled to the 640x360 frame every backend delivers.
  The connection is re-opened if it drops.

Why our own client: the Python clients are unmaintained and do not fit. pyardrone strips
a PaVE header only when a TCP read happens to start with one and pipes the rest through a
local UDP port into an OpenCV capture (no reassembly, no resync, an extra open port);
python-ardrone decodes only the AR.Drone 1.0 video and has no bottom camera. The
reference implementations (ardrone_autonomy, node-ar-drone) are C++/ROS and JavaScript.
The protocol is small: three pure codecs (robots.ardrone.at, .navdata, .pave) and this
class, all tested against a loopback emulator that speaks the same bytes. Their behaviour
(signs, ACK handshake, REF held while flying) follows ardrone_autonomy and node-ar-drone.

Times: frame stamps are the WallClock time the frame finished decoding (the drone sends
no capture time we could map to our clock); navdata and video ages come from the same
clock.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from control.command import VelocityCommand
from robots.ardrone.at import CTRL_ACK, CTRL_CFG_GET, VIDEO_CHANNEL_BOTTOM, ATEncoder, Pcmd
from robots.ardrone.navdata import (NAVDATA_INIT, DroneStateBits, NavdataError, NavdataPacket,
                                    parse_navdata)
from robots.ardrone.video_link import FRAME_SIZE, VideoLink
from robots.clock import WallClock
from robots.interfaces import AccessUnit, Drone, FlightState, FrameView, LinkReport, LinkStatus, NavData, Observation
from robots.profiles import PlatformProfile, load_profile
from robots.video import RateLimitedLog

log = logging.getLogger(__name__)

AT_PORT = 5556
NAVDATA_PORT = 5554
VIDEO_PORT = 5555
CONTROL_PORT = 5559
URL_SCHEME = "ardrone2"

COMMAND_PERIOD_S = 0.030         # SDK: "sending the AT commands every 30 ms"
# After a command the caller sent itself, the first repeat waits a little longer than a
# period: a 30 Hz tick loop (33 ms) then never gets a needless repeat 3 ms before its next
# command, and a stalled loop is still covered well inside the drone's 50 ms watchdog.
REPEAT_AFTER_SEND_S = 0.040
NAVDATA_REQUEST_S = 0.5          # re-send the wake-up after this long without navdata
CONFIG_RESEND_S = 0.1            # AT*CONFIG / AT*CTRL repeated until navdata answers
STALE_SEQUENCE_WINDOW = 1000     # an older navdata sequence within this is a late packet
STALE_RUN_RESTART = 3            # ... unless this many come in a row: the drone restarted
WARN_PERIOD_S = 2.0              # at most one warning of a kind per period
FTRIM_REPEATS = 10               # node-ar-drone's Client.ftrim: 10 datagrams
_NO_NAVDATA = NavData(altitude_m=0.0, battery_pct=0.0, state=FlightState.LANDED)


@dataclass(frozen=True)
class LinkCounters:
    """What went over the links so far (for tests, logs and the operator)."""

    at_datagrams: int
    navdata_packets: int
    navdata_rejected: int
    frames_decoded: int
    video_bytes_skipped: int
    video_reconnects: int


class ARDroneDrone(Drone):
    """An AR.Drone 2.0 at `host`. Construction does no I/O; `connect()` opens the links."""

    def __init__(self, host: str, *, at_port: int = AT_PORT, navdata_port: int = NAVDATA_PORT,
                 video_port: int = VIDEO_PORT, control_port: int = CONTROL_PORT, clock: WallClock, video_channel: int = VIDEO_CHANNEL_BOTTOM,
                 command_period_s: float = COMMAND_PERIOD_S, profile: PlatformProfile | None = None) -> None:
        if not host:
            raise ValueError("the AR.Drone's address is required (there is no default).")
        for name, port in (("at_port", at_port), ("navdata_port", navdata_port), ("video_port", video_port),
                           ("control_port", control_port)):
            if not isinstance(port, int) or not 1 <= port <= 65535:
                raise ValueError(f"{name} must be a port number from 1 to 65535, got {port!r}.")
        if command_period_s <= 0:
            raise ValueError(f"command_period_s must be positive, got {command_period_s!r}.")
        self.host = host
        self.at_port, self.navdata_port, self.video_port = at_port, navdata_port, video_port
        self.control_port = control_port
        self.clock = clock
        self.video_channel = video_channel
        self.command_period_s = command_period_s
        self._profile = profile
        self._encoder = ATEncoder()
        self._lock = threading.Lock()          # state shared with the threads
        self._tx_lock = threading.Lock()       # numbering + sending: keeps sequence order
        self._changed = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._at_sock: socket.socket | None = None
        self._nav_sock: socket.socket | None = None
        self._video = VideoLink(host, video_port, lambda: self.profile.conventions, self._store_frame, self._warn)
        self._warnings: dict[str, RateLimitedLog] = {}   # one rate limit per kind of trouble
        # What we ask of the drone.
        self._takeoff = False
        self._ftrim_left = 0                         # flat-trim datagrams still to send
        self._pcmd = Pcmd()
        self._emergency_target: bool | None = None   # wanted EMERGENCY bit while toggling
        self._emergency_gap = False                  # send bit 8 clear once before holding it
        self._ref_bit8_sent = False
        self._next_send = 0.0
        self._watchdog_reset_for: int | None = None  # navdata sequence already answered
        # What the drone told us.
        self._packet: NavdataPacket | None = None
        self._navdata: NavData | None = None
        self._navdata_ns: int | None = None
        self._stale_run = 0
        self._first_sequence: int | None = None      # of this connection, for the loss rate
        self._frame: np.ndarray | None = None
        self._frame_ns: int | None = None
        self._frame_count = 0
        self._frame_read = 0
        self._units: list[AccessUnit] = []     # PaVE payloads since the last read, as received
        # Counters.
        self._at_datagrams = 0
        self._navdata_packets = 0
        self._navdata_rejected = 0
        self._closed = False
        self._connect_started = time.monotonic()
        self._link_error: OSError | None = None        # the last socket error, for connect's sentence

    @property
    def profile(self) -> PlatformProfile:
        if self._profile is None:
            self._profile = load_profile("ardrone2")
        return self._profile

    # Lifecycle -------------------------------------------------------------------------
    def connect(self, timeout_s: float = 5.0) -> None:
        """Wake navdata, switch it to demo mode, select the camera, open the video and wait
        for the first frame; raises ConnectionError (after closing everything) if the drone
        does not answer within `timeout_s`."""
        if self._threads:
            return
        if self._closed:
            raise ConnectionError("this ARDroneDrone was closed; make a new one to reconnect.")
        self._connect_started = time.monotonic()
        self._link_error = None
        deadline = self._connect_started + timeout_s
        try:
            self._at_sock = self._udp(self.at_port)
            self._nav_sock = self._udp(self.navdata_port)
            self._start(self._navdata_loop, "ardrone-navdata")
            self._start(self._sender_loop, "ardrone-at")
            self._wait(lambda: self._packet is not None, deadline,
                       f"no navdata from {self.host}:{self.navdata_port}")
            self._configure("general:navdata_demo", "TRUE", deadline)
            self._wait(lambda: self._navdata is not None, deadline, "navdata did not switch to demo mode")
            self._configure("video:video_channel", str(self.video_channel), deadline)
            self._start(lambda: self._video.run(self._stop), "ardrone-video")
            self._wait(lambda: self._frame_count > 0, deadline,
                       f"no video from {self.host}:{self.video_port}")
        except BaseException as error:
            self._shutdown()
            if isinstance(error, ConnectionError):
                raise
            if isinstance(error, OSError):
                raise ConnectionError(f"cannot reach the AR.Drone at {self.host}: {error}") from error
            raise
        log.info("connected to the AR.Drone at %s (AT %d, navdata %d, video %d)", self.host,
                 self.at_port, self.navdata_port, self.video_port)

    def close(self) -> None:
        """Stop the threads and close the sockets; tells a flying drone to land first,
        since nothing will command it afterwards. Safe to call twice."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._shutdown()

    def _shutdown(self) -> None:
        with self._lock:
            flying = self._navdata is not None and self._navdata.state != FlightState.LANDED
            self._takeoff = False
            self._pcmd = Pcmd()
        if flying and self._at_sock is not None:
            log.warning("closing the link while the drone is airborne: sending land")
            for _ in range(3):
                self._transmit()
        self._stop.set()
        self._video.interrupt()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        self._threads.clear()
        for sock in (self._at_sock, self._nav_sock):
            if sock is not None:
                sock.close()
        self._at_sock = self._nav_sock = None
        self._stop = threading.Event()      # a failed connect may be retried

    def __enter__(self) -> "ARDroneDrone":
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Drone interface -------------------------------------------------------------------
    def takeoff(self) -> None:
        with self._lock:
            # Flat trim (the firmware's level reference) on the ground, once per take-off
            # request, never while the drone may already be climbing: the take-off REF
            # waits until the FTRIM_REPEATS datagrams carrying it have gone.
            trim = not self._takeoff and (self._navdata is None or self._navdata.state == FlightState.LANDED)
            self._takeoff = True
            self._ftrim_left = FTRIM_REPEATS if trim else 0
            self._pcmd = Pcmd()
        self._transmit()

    def land(self) -> None:
        with self._lock:
            self._takeoff = False
            self._ftrim_left = 0
            self._pcmd = Pcmd()
        self._transmit()

    def emergency(self) -> None:
        """Cut the motors now (AT*REF bit 8), wherever the drone is."""
        with self._lock:
            self._takeoff = False
            self._pcmd = Pcmd()
            self._toggle_emergency(True)
        self._transmit()

    def reset_emergency(self) -> None:
        """Leave the emergency state (motors stay off; take off again to fly)."""
        with self._lock:
            self._toggle_emergency(False)
        self._transmit()

    def _toggle_emergency(self, target: bool) -> None:
        # Bit 8 toggles the state; it is held (as node-ar-drone does) until navdata shows
        # the wanted state. A new request right after the last one first sends the bit
        # clear once, so the drone sees a fresh 0 -> 1 edge and not one long press.
        self._emergency_gap = self._ref_bit8_sent
        self._emergency_target = target

    def send(self, command: VelocityCommand) -> None:
        with self._lock:
            self._pcmd = Pcmd.from_velocity(command)
        self._transmit()

    def read(self) -> Observation:
        with self._lock:
            now = self.clock.now_ns()
            navdata = self._navdata or _NO_NAVDATA
            video, self._units = tuple(self._units), []
            if self._frame_count != self._frame_read and self._frame is not None:
                self._frame_read = self._frame_count
                return Observation(self._frame, self._frame_ns, navdata, video)
            return Observation(None, now, navdata, video)

    def frame_view(self) -> FrameView:
        # Cut from the decoded picture less PaVE's padding (its top-left display size, so the
        # crop is in the decoded buffer's pixels too); connect waits for the first picture,
        # so a log opened after it records the stream's real size (640x360 by default, or
        # e.g. 320x240 from an older firmware's video codec).
        width, height = self._video.picture_size or FRAME_SIZE
        return self.profile.conventions.frame_view(width, height, *FRAME_SIZE)

    def link(self) -> LinkStatus:
        now = self.clock.now_ns()
        with self._lock:
            nav, video = self._navdata_ns, self._frame_ns
        age = lambda t: math.inf if t is None else max(0.0, (now - t) * 1e-9)  # noqa: E731
        return LinkStatus(navdata_age_s=age(nav), video_age_s=age(video))

    # Introspection ---------------------------------------------------------------------
    @property
    def last_packet(self) -> NavdataPacket | None:
        """The latest accepted navdata packet, every field parsed."""
        return self._packet

    def report(self, timeout_s: float = 2.0) -> LinkReport:
        """Firmware version (read from the control port), the share of navdata packets
        that arrived (from their sequence numbers) and the counters."""
        config = self.read_config(timeout_s)
        with self._lock:
            packet, first = self._packet, self._first_sequence
            counters = LinkCounters(self._at_datagrams, self._navdata_packets, self._navdata_rejected,
                                    self._frame_count, self._video.skipped_bytes, self._video.reconnects)
            errors = self._video.decode_errors
        quality = None
        if packet is not None and first is not None and packet.sequence >= first:
            sent = packet.sequence - first + 1
            quality = f"{min(100.0, 100.0 * counters.navdata_packets / sent):.0f}% of navdata packets arrived"
        return LinkReport(firmware=config.get("general:num_version_soft"), link_quality=quality,
                          navdata_packets=counters.navdata_packets, navdata_rejected=counters.navdata_rejected,
                          frames_decoded=counters.frames_decoded, decode_errors=errors)

    def read_config(self, timeout_s: float = 2.0) -> dict[str, str]:
        """The drone's configuration as key -> value ({} when it does not answer in time)."""
        if self._at_sock is None:
            raise RuntimeError("ARDroneDrone is not connected: call connect() first")
        try:
            sock = socket.create_connection((self.host, self.control_port), timeout=timeout_s)
        except OSError as error:
            self._warn("control", f"no configuration from {self.host}:{self.control_port}: {error}")
            return {}
        data = b""
        deadline = time.monotonic() + timeout_s
        with sock:
            sock.settimeout(0.3)
            self._transmit(extra=[lambda: self._encoder.ctrl(CTRL_CFG_GET)])
            while time.monotonic() < deadline:
                try:
                    chunk = sock.recv(65536)
                except socket.timeout:
                    if data:
                        break            # the whole file came; the drone keeps the link open
                    self._transmit(extra=[lambda: self._encoder.ctrl(CTRL_CFG_GET)])
                    continue
                if not chunk:
                    break
                data += chunk
        config = {}
        for line in data.decode("ascii", errors="replace").replace("\0", "").splitlines():
            key, sep, value = line.partition("=")
            if sep:
                config[key.strip()] = value.strip()
        return config

    def counters(self) -> LinkCounters:
        with self._lock:
            return LinkCounters(self._at_datagrams, self._navdata_packets, self._navdata_rejected,
                                self._frame_count, self._video.skipped_bytes, self._video.reconnects)

    # AT commands -----------------------------------------------------------------------
    def _transmit(self, extra: list[Callable[[], str]] | None = None, *, repeat: bool = False) -> None:
        """One datagram with the current REF and PCMD (after any `extra` commands, and
        after AT*COMWDG when the drone's watchdog fired), numbered in sending order.

        Lock order: _tx_lock, then _lock; nobody calls this while holding _lock."""
        sock = self._at_sock
        if sock is None:
            return
        with self._tx_lock:
            with self._lock:
                takeoff, pcmd = self._takeoff, self._pcmd
                ftrim = self._ftrim_left > 0
                if ftrim:
                    self._ftrim_left -= 1
                    takeoff = False               # trim first, on the ground
                emergency = self._emergency_target is not None and not self._emergency_gap
                self._emergency_gap = False
                self._ref_bit8_sent = emergency
                packet = self._packet
                reset_watchdog = (packet is not None and packet.has(DroneStateBits.COM_WATCHDOG)
                                  and self._watchdog_reset_for != packet.sequence)
                if reset_watchdog:
                    self._watchdog_reset_for = packet.sequence
            parts = []
            if reset_watchdog:
                # ARDroneLib keeps counting after the watchdog (the guide's "restart at 1"
                # relies on firmware taking 1 as a reset, which nobody has confirmed).
                parts.append(self._encoder.comwdg())
            if ftrim:
                parts.append(self._encoder.ftrim())
            parts += [build() for build in extra or []]
            parts.append(self._encoder.ref(takeoff=takeoff, emergency=emergency))
            parts.append(self._encoder.pcmd(pcmd))
            try:
                sock.send("".join(parts).encode("ascii"))
            except OSError as error:        # e.g. ICMP port unreachable from a previous send
                self._warn("at-send", f"AT command datagram not sent: {error}", error)
                return
            wait = self.command_period_s if repeat else max(self.command_period_s, REPEAT_AFTER_SEND_S)
            self._next_send = time.monotonic() + wait
            with self._lock:
                self._at_datagrams += 1

    def _sender_loop(self) -> None:
        while not self._stop.is_set():
            delay = self._next_send - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
                continue
            self._transmit(repeat=True)

    def _configure(self, key: str, value: str, deadline: float) -> None:
        """AT*CONFIG with the SDK's acknowledgement: repeat it until navdata shows the
        command-ACK bit, then AT*CTRL=5 until the bit clears."""
        def ack() -> bool:
            return self._packet is not None and self._packet.has(DroneStateBits.COMMAND_ACK)
        self._repeat(lambda: self._encoder.ctrl(CTRL_ACK), lambda: not ack(), deadline,
                     f"the drone did not clear an earlier acknowledgement before {key}")
        self._repeat(lambda: self._encoder.config(key, value), ack, deadline,
                     f"the drone did not acknowledge AT*CONFIG {key}={value}")
        self._repeat(lambda: self._encoder.ctrl(CTRL_ACK), lambda: not ack(), deadline,
                     f"the drone did not clear the acknowledgement of {key}")

    def _repeat(self, build: Callable[[], str], done: Callable[[], bool], deadline: float,
                failure: str) -> None:
        while True:
            with self._lock:
                if done():
                    return
            if time.monotonic() >= deadline:
                raise self._gave_up(failure)
            self._transmit(extra=[build])
            with self._lock:
                self._changed.wait(min(CONFIG_RESEND_S, max(0.0, deadline - time.monotonic())))

    # Navdata ---------------------------------------------------------------------------
    def _navdata_loop(self) -> None:
        sock = self._nav_sock
        sock.settimeout(0.05)
        last_request = -math.inf
        last_packet = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if (self._packet is None or now - last_packet > NAVDATA_REQUEST_S) and \
                    now - last_request > NAVDATA_REQUEST_S / 5:
                last_request = now
                try:
                    sock.send(NAVDATA_INIT)
                except OSError as error:
                    self._warn("nav-send", f"navdata wake-up not sent: {error}", error)
            try:
                data = sock.recv(65536)
            except socket.timeout:
                continue
            except OSError as error:     # ICMP unreachable while the drone's port is closed
                if self._stop.is_set():
                    return
                self._warn("nav-recv", f"navdata receive failed: {error}", error)
                self._stop.wait(0.05)
                continue
            if self._accept_navdata(data):
                last_packet = time.monotonic()

    def _accept_navdata(self, data: bytes) -> bool:
        try:
            packet = parse_navdata(data)
        except NavdataError as error:
            with self._lock:
                self._navdata_rejected += 1
            self._warn("navdata", f"rejected a {len(data)}-byte navdata packet: {error}")
            return False
        with self._changed:
            last = self._packet
            if last is not None and 0 <= last.sequence - packet.sequence < STALE_SEQUENCE_WINDOW \
                    and self._stale_run < STALE_RUN_RESTART:
                self._stale_run += 1
                return False    # a late or repeated datagram, not news
            # Several "old" packets in a row (or a big step back) mean the drone restarted
            # its count: follow it.
            self._stale_run = 0
            if self._first_sequence is None or (last is not None and packet.sequence < last.sequence):
                self._first_sequence = packet.sequence
            self._packet = packet
            self._navdata_packets += 1
            self._navdata_ns = self.clock.now_ns()
            navdata = packet.to_navdata(self.profile.conventions)
            if navdata is not None:
                self._navdata = navdata
            if self._emergency_target is not None and packet.has(DroneStateBits.EMERGENCY) == self._emergency_target:
                self._emergency_target = None
            self._changed.notify_all()
        if packet.has(DroneStateBits.COM_WATCHDOG):
            self._transmit()        # answer with AT*COMWDG now, not at the next period
        return True

    def _store_frame(self, unit: AccessUnit, image: np.ndarray | None) -> None:
        """The access unit as received and, when it decoded, its frame: together, so a read
        never sees one without the other."""
        with self._changed:
            self._units.append(unit)
            if image is None:
                return
            image.setflags(write=False)
            self._frame = image
            self._frame_ns = self.clock.now_ns()
            self._frame_count += 1
            self._changed.notify_all()

    # Helpers ---------------------------------------------------------------------------
    def _warn(self, kind: str, message: str, error: OSError | None = None) -> None:
        """A warning about bad input or a broken link, at most one per kind and period; a
        socket `error` is kept for the sentence a failed connect ends with."""
        if error is not None:
            self._link_error = error
        self._warnings.setdefault(kind, RateLimitedLog(log, WARN_PERIOD_S)).warning("%s", message)

    def _udp(self, port: int) -> socket.socket:
        """A UDP socket on an ephemeral local port, connected to the drone's `port` so the
        kernel drops datagrams from anyone else (the drone answers to our source port)."""
        family = socket.getaddrinfo(self.host, port, type=socket.SOCK_DGRAM)[0][0]
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.connect((self.host, port))
        except OSError:
            sock.close()
            raise
        return sock

    def _start(self, target: Callable[[], None], name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _gave_up(self, failure: str) -> ConnectionError:
        """What a connect that ran out of time says: what did not come, after how long, and
        the socket's own reason when it had one (refused: nothing listens there)."""
        elapsed = time.monotonic() - self._connect_started
        error = self._link_error
        if isinstance(error, ConnectionRefusedError):
            why = (f": {self.host} refused the datagrams (nothing listens on the AR.Drone's ports there; is it "
                   f"the drone's address and is this machine on its Wi-Fi?)")
        elif error is not None:
            why = f" (the last socket error: {error.strerror or error})"
        else:
            why = ""
        return ConnectionError(f"{failure} in {elapsed:.1f} s{why}.")

    def _wait(self, condition: Callable[[], bool], deadline: float, failure: str) -> None:
        with self._changed:
            while not condition():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise self._gave_up(failure)
                self._changed.wait(min(remaining, 0.1))
