"""ARDroneEmulator: a fake AR.Drone 2.0 on 127.0.0.1 that speaks the real bytes, backed by
the simulator (tests/emulators/physics.py RealTimeSim).

Ports are ephemeral (chosen by the OS for each emulator), never the drone's 5554-5556, and
every socket is bound to the loopback address. What it does, as the 2.x firmware does:

- AT commands (UDP): parsed with the same rules as the drone: commands whose sequence
  number is not above the last one are dropped, 1 restarts the count; AT*REF take-off /
  land / emergency toggle (bit 8, on its rising edge), AT*PCMD to the physics (hover mode
  when the progressive flag is off), AT*CONFIG (sets the command-ACK state bit until
  AT*CTRL=5), AT*COMWDG, AT*FTRIM. A datagram that does not parse is recorded as
  "malformed" and ignored.
- Communication watchdog: no AT command for 50 ms sets state bit 30 until AT*COMWDG; no
  command for 2 s while airborne and the physics hovers (RealTimeSim's watchdog).
- Navdata (UDP): answers the client's wake-up; sends bootstrap packets (header and
  checksum only) until general:navdata_demo is TRUE, then the demo option, 15 per second.
- Video (TCP): one client at a time; PaVE-framed H.264 (PyAV/libx264 through
  robots.video.H264Encoder), a new encoder (so an IDR with SPS/PPS first) per connection.
  Until video:video_channel is 1 it streams the front camera, a flat grey picture.

Test hooks: `send_raw_navdata` / `send_raw_video` put arbitrary bytes on the wire,
`force_com_watchdog` raises bit 30, `physics.go_silent()` stops navdata and video.
"""

from __future__ import annotations

import logging
import queue
import socket
import threading
import time
from dataclasses import dataclass

import cv2
import numpy as np

from robots.ardrone.at import (CTRL_ACK, PCMD_PROGRESSIVE, REF_EMERGENCY, REF_TAKEOFF, VIDEO_CHANNEL_BOTTOM,
                               ATCommand, ATParseError, parse_datagram)
from robots.ardrone.navdata import ControlState, DroneStateBits, NavdataDemo, build_navdata
from robots.ardrone.pave import FrameType, pave_frame
from robots.interfaces import FlightState
from robots.sim.simulator import Simulation
from robots.video import H264Encoder
from tests.emulators.physics import RealTimeSim, Snapshot

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
COM_WATCHDOG_S = 0.050          # SDK 7.1.2: no traffic for 50 ms sets the watchdog bit
COM_LOST_S = 2.0                # two commands must come within 2 s or the link is lost
NAVDATA_RATE_HZ = 15.0          # navdata_demo rate
LOW_BATTERY_PCT = 20.0
FRONT_GREY = 96                 # what the front camera "sees" here: a flat picture

# Always on, as a healthy drone reports: threads running, camera ready, PIC version ok.
BASE_STATE = (DroneStateBits.VIDEO_ENABLED | DroneStateBits.CAMERA_READY | DroneStateBits.PIC_VERSION_OK
              | DroneStateBits.ATCODEC_THREAD_ON | DroneStateBits.NAVDATA_THREAD_ON
              | DroneStateBits.VIDEO_THREAD_ON | DroneStateBits.ACQUISITION_THREAD_ON)


@dataclass(frozen=True)
class ReceivedAT:
    """One accepted AT command with its arrival time (time.monotonic_ns())."""

    wall_ns: int
    command: ATCommand


def _nal_units(data: bytes) -> list[tuple[int, int, int]]:
    """(start, end, nal_type) of each Annex-B NAL unit, start codes included."""
    starts = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        begin = i - 1 if i > 0 and data[i - 1] == 0 else i     # 4-byte start code
        starts.append((begin, i + 3))
        i = data.find(b"\x00\x00\x01", i + 3)
    units = []
    for k, (begin, payload) in enumerate(starts):
        end = starts[k + 1][0] if k + 1 < len(starts) else len(data)
        if payload < len(data):
            units.append((begin, end, data[payload] & 0x1F))
    return units


class ARDroneEmulator:
    """Wraps a Simulation; `start()` opens the sockets and the physics, `stop()` closes all."""

    def __init__(self, sim: Simulation, *, video_size: tuple[int, int] | None = None,
                 navdata_rate_hz: float = NAVDATA_RATE_HZ, gop: int = 15) -> None:
        cam = sim.profile.camera
        self.video_size = video_size or (cam.width, cam.height)
        self.navdata_every = max(1, round(cam.frame_rate / navdata_rate_hz))
        self.gop = gop
        self.physics = RealTimeSim(sim, command_timeout_s=COM_LOST_S, timeout_action="hover",
                                   name="ardrone-physics")
        self.at_sock = self._bound(socket.SOCK_DGRAM)
        self.navdata_sock = self._bound(socket.SOCK_DGRAM)
        self.video_listener = self._bound(socket.SOCK_STREAM)
        self.video_listener.listen(1)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        # Firmware state.
        self.config: dict[str, str] = {}
        self.received: list[ReceivedAT] = []
        self.malformed = 0
        self.stale = 0
        self._last_seq = 0
        self._last_at_ns = time.monotonic_ns()
        self._command_ack = False
        self._com_watchdog = False
        self._emergency = False
        self._emergency_bit_held = False
        self._hovering = True
        self._navdata_client: tuple[str, int] | None = None
        self._navdata_seq = 0
        self.navdata_sent = 0
        # Video: the physics thread leaves the latest frame here; the video thread sends.
        self._video_queue: queue.Queue[tuple[str, object]] = queue.Queue(maxsize=4)
        self.frames_sent = 0
        self.payloads_sent: list[bytes] = []     # every H.264 access unit, as sent
        self.video_connections = 0

    @staticmethod
    def _bound(kind: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, kind)
        sock.bind((HOST, 0))
        return sock

    # Addresses -------------------------------------------------------------------------
    @property
    def at_port(self) -> int:
        return self.at_sock.getsockname()[1]

    @property
    def navdata_port(self) -> int:
        return self.navdata_sock.getsockname()[1]

    @property
    def video_port(self) -> int:
        return self.video_listener.getsockname()[1]

    @property
    def url(self) -> str:
        return (f"ardrone2://{HOST}?at_port={self.at_port}&navdata_port={self.navdata_port}"
                f"&video_port={self.video_port}")

    @property
    def ports(self) -> dict[str, int]:
        return {"at_port": self.at_port, "navdata_port": self.navdata_port, "video_port": self.video_port}

    # Lifecycle -------------------------------------------------------------------------
    def start(self) -> "ARDroneEmulator":
        self.physics.add_listener(self._on_step)
        for target, name in ((self._at_loop, "emu-at"), (self._navdata_loop, "emu-navdata"),
                             (self._video_loop, "emu-video")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            self._threads.append(thread)
            thread.start()
        self.physics.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.physics.stop()
        for sock in (self.at_sock, self.navdata_sock, self.video_listener):
            sock.close()
        for thread in self._threads:
            thread.join(timeout=2.0)

    def __enter__(self) -> "ARDroneEmulator":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # Test hooks ------------------------------------------------------------------------
    def send_raw_navdata(self, data: bytes) -> None:
        """Send these bytes to the navdata client as if they were a packet."""
        client = self._navdata_client
        if client is None:
            raise RuntimeError("no navdata client has woken the emulator yet")
        self.navdata_sock.sendto(data, client)

    def send_raw_video(self, data: bytes) -> None:
        """Write these bytes on the video stream between two frames."""
        self._video_queue.put(("raw", data), timeout=1.0)

    def force_com_watchdog(self) -> None:
        with self._lock:
            self._com_watchdog = True

    def commands(self, name: str) -> list[ReceivedAT]:
        with self._lock:
            return [r for r in self.received if r.command.name == name]

    @property
    def state_bits(self) -> DroneStateBits:
        snapshot = self.physics.latest()
        return self._state(snapshot.state if snapshot else FlightState.LANDED,
                           snapshot.battery_pct if snapshot else 100.0)

    # AT commands -----------------------------------------------------------------------
    def _at_loop(self) -> None:
        self.at_sock.settimeout(0.02)
        while not self._stop.is_set():
            self._check_watchdog()
            try:
                data, _ = self.at_sock.recvfrom(4096)
            except socket.timeout:
                continue
            except OSError:
                return
            try:
                commands = parse_datagram(data)
            except ATParseError as error:
                self.malformed += 1
                self.physics.note("malformed", data)
                log.info("emulator: ignored a malformed AT datagram: %s", error)
                continue
            with self._lock:
                self._last_at_ns = time.monotonic_ns()
            for command in commands:
                self._execute(command, data)

    def _check_watchdog(self) -> None:
        with self._lock:
            if (time.monotonic_ns() - self._last_at_ns) * 1e-9 > COM_WATCHDOG_S:
                self._com_watchdog = True

    def _execute(self, command: ATCommand, raw: bytes) -> None:
        with self._lock:
            if command.seq != 1 and command.seq <= self._last_seq:
                self.stale += 1       # the firmware ignores old sequence numbers
                return
            self._last_seq = command.seq
            self.received.append(ReceivedAT(time.monotonic_ns(), command))
        try:
            handler = getattr(self, f"_at_{command.name.lower()}", None)
            if handler is None:
                self.physics.note(f"at:{command.name}", raw)
            else:
                handler(command, raw)
        except ATParseError as error:
            self.malformed += 1
            self.physics.note("malformed", raw)
            log.info("emulator: ignored AT*%s: %s", command.name, error)

    def _at_ref(self, command: ATCommand, raw: bytes) -> None:
        (value,) = command.ints()
        emergency_bit = bool(value & REF_EMERGENCY)
        with self._lock:
            rising = emergency_bit and not self._emergency_bit_held
            self._emergency_bit_held = emergency_bit
            if rising:
                self._emergency = not self._emergency
                entered = self._emergency
            else:
                entered = False
            emergency = self._emergency
        state = self._state_now()
        if entered:
            # Motors cut. The simulator has no free fall; it comes down as in a landing.
            self.physics.land(raw)
            return
        if emergency:
            self.physics.note("ref", raw)
            return
        if value & REF_TAKEOFF:
            if state == FlightState.LANDED:
                self.physics.takeoff(raw)
            else:
                self.physics.note("ref", raw)
        elif state in (FlightState.FLYING, FlightState.TAKING_OFF):
            self.physics.land(raw)
        else:
            self.physics.note("ref", raw)

    def _at_pcmd(self, command: ATCommand, raw: bytes) -> None:
        pcmd = command.pcmd()
        with self._lock:
            self._hovering = not pcmd.flag & PCMD_PROGRESSIVE
        self.physics.move(pcmd.to_velocity(), raw)

    def _at_config(self, command: ATCommand, raw: bytes) -> None:
        if len(command.args) != 2:
            raise ATParseError(f"AT*CONFIG takes a key and a value, got {command.args}")
        key, value = command.args
        with self._lock:
            self.config[key] = value
            self._command_ack = True
        self.physics.note("config", raw)

    def _at_ctrl(self, command: ATCommand, raw: bytes) -> None:
        mode = command.ints()[0]
        if mode == CTRL_ACK:
            with self._lock:
                self._command_ack = False
        self.physics.note("ctrl", raw)

    def _at_comwdg(self, command: ATCommand, raw: bytes) -> None:
        with self._lock:
            self._com_watchdog = False
        self.physics.note("comwdg", raw)

    def _at_ftrim(self, command: ATCommand, raw: bytes) -> None:
        self.physics.note("ftrim", raw)

    def _state_now(self) -> FlightState:
        snapshot = self.physics.latest()
        return snapshot.state if snapshot is not None else FlightState.LANDED

    # Navdata ---------------------------------------------------------------------------
    def _navdata_loop(self) -> None:
        self.navdata_sock.settimeout(0.1)
        while not self._stop.is_set():
            try:
                data, address = self.navdata_sock.recvfrom(64)
            except socket.timeout:
                continue
            except OSError:
                return
            if data[:1] == b"\x01":
                if self._navdata_client != address:
                    log.info("emulator: navdata client at %s:%d", *address)
                self._navdata_client = address

    def _state(self, flight: FlightState, battery_pct: float) -> DroneStateBits:
        with self._lock:
            bits = BASE_STATE
            demo = self.config.get("general:navdata_demo", "FALSE").upper() == "TRUE"
            bits |= DroneStateBits.NAVDATA_DEMO if demo else DroneStateBits.NAVDATA_BOOTSTRAP
            if self._command_ack:
                bits |= DroneStateBits.COMMAND_ACK
            if self._com_watchdog:
                bits |= DroneStateBits.COM_WATCHDOG
            if self._emergency:
                bits |= DroneStateBits.EMERGENCY
        if flight != FlightState.LANDED:
            bits |= DroneStateBits.FLYING
        if battery_pct < LOW_BATTERY_PCT:
            bits |= DroneStateBits.LOW_BATTERY
        return bits

    def _control_state(self, flight: FlightState) -> ControlState:
        with self._lock:
            if self._emergency:
                return ControlState.DEFAULT
            hovering = self._hovering
        return {FlightState.LANDED: ControlState.LANDED,
                FlightState.TAKING_OFF: ControlState.TRANS_TAKEOFF,
                FlightState.LANDING: ControlState.TRANS_LANDING,
                FlightState.FLYING: ControlState.HOVERING if hovering else ControlState.FLYING}[flight]

    def navdata_packet(self, snapshot: Snapshot) -> bytes:
        """The packet the drone would send now (bootstrap or demo)."""
        bits = self._state(snapshot.state, snapshot.battery_pct)
        demo = None
        if bits & DroneStateBits.NAVDATA_DEMO:
            nav = snapshot.navdata
            roll, pitch, yaw = nav.attitude or (0.0, 0.0, 0.0)
            forward, left = nav.velocity or (0.0, 0.0)
            demo = NavdataDemo.from_flu(control_state=self._control_state(snapshot.state),
                                        altitude_m=nav.altitude_m, battery_pct=snapshot.battery_pct,
                                        roll=roll, pitch=pitch, yaw=yaw, forward_mps=forward, left_mps=left,
                                        up_mps=snapshot.truth.drone_velocity[2], num_frames=snapshot.seq)
        self._navdata_seq += 1
        return build_navdata(bits, self._navdata_seq, vision_flag=1, demo=demo)

    # The physics thread ----------------------------------------------------------------
    def _on_step(self, snapshot: Snapshot) -> None:
        client = self._navdata_client
        if client is not None and snapshot.seq % self.navdata_every == 0:
            try:
                self.navdata_sock.sendto(self.navdata_packet(snapshot), client)
                self.navdata_sent += 1
            except OSError:
                pass              # closed while stopping, or the client went away
        if snapshot.frame is not None:
            try:
                self._video_queue.put_nowait(("frame", snapshot))
            except queue.Full:
                pass              # the video thread is behind: drop, as the drone would

    # Video -----------------------------------------------------------------------------
    def _video_loop(self) -> None:
        self.video_listener.settimeout(0.1)
        while not self._stop.is_set():
            try:
                conn, _ = self.video_listener.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            self.video_connections += 1
            with conn:
                self._stream(conn)

    def _stream(self, conn: socket.socket) -> None:
        width, height = self.video_size
        encoder = H264Encoder(width, height, self.physics.frame_rate, gop=self.gop)
        frame_number = 0
        while not self._stop.is_set():
            try:
                kind, item = self._video_queue.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                if kind == "raw":
                    conn.sendall(item)
                    continue
                if self.physics.silent:
                    continue
                conn.sendall(self._pave(encoder, item, frame_number))
                frame_number += 1
                self.frames_sent += 1
            except OSError:
                return            # the client closed the stream

    def _pave(self, encoder: H264Encoder, snapshot: Snapshot, frame_number: int) -> bytes:
        width, height = self.video_size
        with self._lock:
            bottom = self.config.get("video:video_channel") == str(VIDEO_CHANNEL_BOTTOM)
        if bottom:
            image = snapshot.frame
            if image.shape[1::-1] != (width, height):
                image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
        else:
            image = np.full((height, width, 3), FRONT_GREY, np.uint8)
        payload = encoder.encode(np.ascontiguousarray(image))
        self.payloads_sent.append(payload)
        units = _nal_units(payload)
        types = [t for _, _, t in units]
        sizes = {t: end - begin for begin, end, t in units}
        return pave_frame(payload, encoded_width=(width + 15) // 16 * 16, encoded_height=(height + 15) // 16 * 16,
                          display_width=width, display_height=height, frame_number=frame_number,
                          timestamp_ms=snapshot.sim_ns // 1_000_000,
                          frame_type=FrameType.IDR if 5 in types else FrameType.P,
                          header1_size=min(255, sizes.get(7, 0)) if 5 in types else 0,
                          header2_size=min(255, sizes.get(8, 0)) if 5 in types else 0)
