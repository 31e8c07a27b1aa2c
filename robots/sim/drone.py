"""The simulated drone: flight state machine, dynamics, drift, the delayed command link,
the delayed and noisy bottom camera, navdata, battery, riding on the CoBot and the
judgement of where it landed; and the faults of robots.sim.faults that act on them."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from control.command import VelocityCommand
from perception.portable import baseline_kernels
from robots.interfaces import AccessUnit, Drone, FlightState, NavData, Observation, Pose2D
from robots.profiles import NoiseLevel, PlatformProfile
from robots.sim.camera import BottomCameraRenderer, CameraPose, project
from robots.sim.cobot import SimCoBot
from robots.sim.estimates import Estimates, StateString
from robots.sim.dynamics import CommandLink, DriftProcess, DroneState, FlightDrift, FlightModel
from robots.sim.fault_schedule import FaultSchedule
from robots.sim.camera_stream import CameraStream, PoseSample
from robots.sim.floorplan import moved_marker, repaint_markers
from robots.sim.frame_ahead import FrameAhead
from robots.sim.noise import FrameFate

LEG_HEIGHT_M = 0.06          # camera height above the surface when landed
MIN_FLIGHT_HEIGHT_M = 0.15   # the firmware will not descend below this while flying
HISTORY_NS = 1_000_000_000   # keep one second of poses for the video delay


@dataclass(frozen=True)
class LandingResult:
    """Where a landing ended. surface: "cobot" (on its deck) or "floor"; pad_error_m is the
    distance from the pad centre (on the deck) or from the CoBot's centre (floor)."""

    surface: str
    on_pad: bool
    pad_error_m: float
    x: float
    y: float
    stamp_ns: int


class SimDrone(Drone):
    """Drone interface over the simulated world. The simulation calls `step`."""

    def __init__(self, profile: PlatformProfile, noise: NoiseLevel, renderer: BottomCameraRenderer,
                 cobot: SimCoBot, clock: Callable[[], int], rngs: list[np.random.Generator],
                 faults: FaultSchedule | None = None, estimates: Estimates | None = None) -> None:
        """estimates: the estimate-noise models (robots.sim.estimates); None or exact ones
        leave navdata's attitude the true one and the airframe the profile's."""
        self.profile = profile
        self.noise_level = noise
        self._renderer = renderer
        self._cobot = cobot
        self._now = clock
        drift_rng, drift_proc_rng, link_rng, camera_rng, nav_rng, video_rng, estimator_rng = rngs
        self.drift = FlightDrift.draw(profile.drift_for(noise), noise.drift_scale, drift_rng)
        self._drift = DriftProcess(self.drift, drift_proc_rng, estimator_rng)
        self._link = CommandLink(profile.latency, noise.latency_jitter, link_rng)
        self.camera = CameraStream(profile, noise, renderer, camera_rng, self._surface_below)
        self._nav_rng = nav_rng
        lo, hi = profile.latency.video_delay_s
        u = video_rng.random()
        self.video_delay_ns = int(((lo + (hi - lo) * u) if noise.latency_jitter else (lo + hi) / 2) * 1e9)
        self._attitude = estimates.attitude if estimates is not None else None
        airframe = estimates.airframe if estimates is not None else None
        # The airframe flown: the profile's dynamics, or (speed-model mismatch) a drawn
        # variation of them; the mission's SpeedModel is always the profile's.
        self.dynamics = airframe.dynamics if airframe is not None else profile.dynamics
        self._model = FlightModel(self.dynamics, hover_holds_estimate=self.drift.hover_holds_estimate)

        self.state = FlightState.LANDED
        self.s = DroneState()
        self.battery_pct = 100.0
        self.charging = False
        self.landing: LandingResult | None = None
        self._flight_time_s = 0.0
        self._takeoff_target_z = 0.0
        self._takeoff_velocity = (0.0, 0.0)
        self._riding: tuple[float, float, float] | None = (0.0, 0.0, 0.0)  # pose in CoBot frame
        self._history: deque[PoseSample] = deque()
        self._observation: Observation | None = None
        self._observation_read_ns = -1
        self.last_fate = FrameFate(False, False)
        self.commands_sent = 0
        # Faults: their schedule, and what they change about the camera and the link.
        self.faults = faults or FaultSchedule.none()
        self._history_ns = HISTORY_NS + self.faults.max_video_delay_ns()
        self._watchdog_ns = self.faults.watchdog_ns()
        self._base_floor = renderer.floor
        self._floor_key: tuple = (frozenset(), ())
        self._markers = {m.name: m for m in cobot.world.markers}    # where they are now
        self._last_stamp = -1
        self._last_decoded: np.ndarray | None = None
        self._ahead: FrameAhead | None = None     # make_frames_ahead
        self._next_read_ns: Callable[[], int] | None = None
        self._follow_cobot()
        self._record()
        # The state string's resolution and rate (robots.sim.estimates.StateString), when the
        # level's model sets them; None leaves navdata as the simulator has it, as before.
        model = estimates.model if estimates is not None else None
        self.state_string = None if model is None or model.navdata_exact else StateString(
            model, profile.conventions.velocity_frame == "heading0", self.s.yaw)

    # Drone interface -------------------------------------------------------------------
    def takeoff(self) -> None:
        if self.state != FlightState.LANDED or self.battery_pct <= 0:
            return
        self.faults.note_takeoff(self._now())
        surface = self.surface_height(self.s.x, self.s.y)
        self._takeoff_target_z = surface + self.profile.dynamics.takeoff_altitude_m
        climb_s = self.profile.dynamics.takeoff_altitude_m / self.profile.dynamics.takeoff_climb_mps
        off = self.drift.takeoff_offset
        self._takeoff_velocity = (off[0] / climb_s, off[1] / climb_s)
        self._riding = None
        self.charging = False
        self.landing = None
        self._link.clear()
        self.state = FlightState.TAKING_OFF

    def charge(self, on: bool) -> bool:
        if self.profile.battery.charge_rate_pct_per_s <= 0:
            return False
        self.charging = on and self.state == FlightState.LANDED
        if self.charging:
            self.faults.note_charge(self._now())
        return True

    def land(self) -> None:
        if self.state in (FlightState.FLYING, FlightState.TAKING_OFF):
            self.state = FlightState.LANDING

    def send(self, command: VelocityCommand) -> None:
        self.commands_sent += 1
        now = self._now()
        if not self.faults:
            self._link.send(now, command)
            return
        self._link.send(now, command, extra_delay_ns=self.faults.command_delay_ns(now),
                        lost=self.faults.command_lost(now))

    def read(self) -> Observation:
        now = self._now()
        if self._observation is not None and self._observation_read_ns == now:
            return self._observation  # one frame per tick, however often the tree reads
        if self.faults:
            # The faults act on the frame at its read: made in step, never ahead.
            self._update_markers(now)
            extra_delay = self.faults.video_delay_ns(now)
            sample = self._sample_at(now - self.video_delay_ns - extra_delay)
            frame, fate = self.camera.picture(sample)
            held = False
            if frame is not None:
                frame, held = self._video_faults(frame, sample, now, extra_delay)
            video: tuple[AccessUnit, ...] = ()
            if frame is not None and not held:
                frame, video = self.camera.through_codec(frame)
        else:
            made = self._ahead.take(now) if self._ahead is not None else None
            sample, fate, unit = made or self.camera.encoded(self._sample_at(now - self.video_delay_ns))
            # The next frame's render and encode run while this one is decoded and flown.
            self._make_ahead(now)
            frame, video = self.camera.decoded(unit) if unit is not None else (None, ())
        self.last_fate = fate
        if video:
            self._last_decoded = frame
        stamp = sample.stamp_ns if frame is not None else now
        self._observation = Observation(frame=frame, stamp_ns=stamp, navdata=self._navdata(), video=video)
        self._observation_read_ns = now
        return self._observation

    def make_frames_ahead(self, next_read_ns: Callable[[], int]) -> None:
        """Make each frame on a camera thread while the tick before it runs
        (robots.sim.frame_ahead): `next_read_ns()` is the time of the read after the current
        one. The same frames, bit for bit; a world with faults is made in step, as they act
        on the frame at its read."""
        self._next_read_ns = next_read_ns
        self._ahead = FrameAhead()

    def close(self) -> None:
        """End the camera thread, if frames are made ahead."""
        if self._ahead is not None:
            self._ahead.close()
            self._ahead = None

    def _make_ahead(self, now: int) -> None:
        if self._ahead is None:
            return
        read_ns = self._next_read_ns()
        capture_ns = read_ns - self.video_delay_ns
        if capture_ns <= now:       # its pose is in the history already
            sample = self._sample_at(capture_ns)
            self._ahead.start(read_ns, lambda: self.camera.encoded(sample))

    # Simulation ------------------------------------------------------------------------
    def marker_position(self, name: str) -> tuple[float, float] | None:
        """Where a marker of the world is now (a moved_target fault moves it), or None."""
        marker = self._markers.get(name)
        return (marker.x, marker.y) if marker is not None else None

    def surface_height(self, x: float, y: float) -> float:
        """Height of what is directly below (x, y) now: the CoBot's deck or the floor."""
        return self._surface_below(x, y, self._cobot.pose)

    def _surface_below(self, x: float, y: float, cobot: Pose2D) -> float:
        """Height of what is below (x, y) with the CoBot at `cobot`."""
        spec = self._cobot.world.cobot
        if math.hypot(x - cobot.x, y - cobot.y) <= spec.deck_diameter_m / 2:
            return spec.deck_height_m
        return 0.0

    def step(self, dt: float) -> None:
        """Advance the drone by one physics sub-step ending at the clock's current time."""
        now = self._now()
        s = self.s
        if self._attitude is not None:
            self._attitude.step(dt)
        airborne = self.state != FlightState.LANDED
        if airborne:
            self._flight_time_s += dt
            self.battery_pct = max(0.0, self.battery_pct - 100.0 * dt / self.profile.battery.flight_time_s)
        elif self.charging:
            self.battery_pct = min(100.0, self.battery_pct + self.profile.battery.charge_rate_pct_per_s * dt)
        else:
            self.battery_pct = max(0.0, self.battery_pct - self.profile.battery.idle_drain_pct_per_s * dt)
        if self.faults:
            self.battery_pct = self.faults.drain(now, dt, self.battery_pct)
        if self.state == FlightState.LANDED:
            self._follow_cobot()
        elif self.state == FlightState.TAKING_OFF:
            self._settle_attitude(dt)
            s.x += self._takeoff_velocity[0] * dt
            s.y += self._takeoff_velocity[1] * dt
            s.z = min(self._takeoff_target_z, s.z + self.profile.dynamics.takeoff_climb_mps * dt)
            self._link.at(now)   # commands sent during take-off are consumed, not applied
            if s.z >= self._takeoff_target_z - 1e-9:
                s.vx = s.vy = s.vz = 0.0
                self.state = FlightState.FLYING
        elif self.state == FlightState.FLYING:
            if self.battery_pct <= 0.0:
                self.state = FlightState.LANDING   # the firmware lands on an empty battery
            command = self._link.at(now)
            if self._watchdog_ns is not None and now - self._link.received_ns > self._watchdog_ns:
                command = VelocityCommand()        # no command for too long: the firmware hovers
            self._set_drift(now, dt)
            self._model.step(s, command, dt, self._yaw_loop_bias())
            floor = self.surface_height(s.x, s.y) + MIN_FLIGHT_HEIGHT_M
            if s.z < floor:
                s.z, s.vz = floor, 0.0
        elif self.state == FlightState.LANDING:
            self._set_drift(now, dt)
            self._model.step(s, VelocityCommand(), dt, self._yaw_loop_bias())
            s.z -= self.profile.dynamics.landing_descent_mps * dt
            s.vz = 0.0
            surface = self.surface_height(s.x, s.y)
            if s.z <= surface + LEG_HEIGHT_M:
                self._touch_down(surface, now)
        self._record()

    def _yaw_loop_bias(self) -> float:
        """The gyro bias the firmware's yaw loop holds against (0 unless the estimate model
        has yaw_loop_on_gyro): the airframe turns at minus it while the estimate holds."""
        a = self._attitude
        return a.gyro_bias if a is not None and a.model.yaw_loop_on_gyro else 0.0

    def _set_drift(self, now: int, dt: float) -> None:
        s = self.s
        (s.drift_x, s.drift_y), (s.estimate_error_x, s.estimate_error_y) = self._drift.velocity(
            self._flight_time_s, dt)
        if self.faults:
            gx, gy = self.faults.gust_velocity(now)
            s.drift_x += gx
            s.drift_y += gy

    # Faults ------------------------------------------------------------------------------
    def _video_faults(self, frame: np.ndarray, sample: PoseSample, now: int, extra_delay: int
                      ) -> tuple[np.ndarray | None, bool]:
        """What the faults of the schedule do to a frame the camera noise delivered:
        (frame or None, held). held: the video hung, so nothing new arrives and the driver
        repeats the last decoded picture bit for bit (the frame does not go through the codec)."""
        faults = self.faults
        if extra_delay and sample.stamp_ns <= self._last_stamp:
            # The delay grew faster than time passed: no newer frame has arrived yet.
            faults.frames_stalled += 1
            return None, False
        if faults.dropped(now):
            faults.frames_dropped += 1
            return None, False
        if faults.frozen(now):
            faults.frames_frozen += 1
            self._last_stamp = sample.stamp_ns
            if self._last_decoded is not None:
                return self._last_decoded, True
            return frame, False     # hung before the first frame: that one is what it holds
        self._last_stamp = sample.stamp_ns
        for name in faults.watched_markers:
            if self._in_view(name, sample.pose):
                faults.note_sighting(name, now)
        return frame, False

    def _in_view(self, name: str, pose: CameraPose) -> bool:
        """Ground truth: is marker `name` wholly inside this frame (and not covered)?"""
        marker = self._markers.get(name)
        if marker is None or name in self._floor_key[0]:
            return False
        cam = self.profile.camera
        pixel = project(cam, pose, marker.x, marker.y, 0.0)
        if pixel is None or pose.z <= 0.05:
            return False
        r = marker.size_m / 2 * cam.fx / pose.z
        return r <= pixel[0] <= cam.width - r and r <= pixel[1] <= cam.height - r

    def _update_markers(self, now: int) -> None:
        """Swap the floor the camera sees when a marker is covered, uncovered or moved."""
        key = self.faults.markers_changed(now)
        if key == self._floor_key:
            return
        hidden, moved = key
        offsets = {name: (dx, dy) for name, dx, dy in moved}
        world = self._cobot.world
        with baseline_kernels():
            self._renderer.floor = repaint_markers(self._base_floor, world, hidden, offsets)
        self._markers = {m.name: moved_marker(world, m, *offsets[m.name]) if m.name in offsets else m
                         for m in world.markers}
        self._floor_key = key

    def _settle_attitude(self, dt: float) -> None:
        a = 1.0 - math.exp(-dt / self.profile.dynamics.tilt_tau_s)
        self.s.roll -= self.s.roll * a
        self.s.pitch -= self.s.pitch * a

    def _touch_down(self, surface: float, now: int) -> None:
        s = self.s
        s.z = surface + LEG_HEIGHT_M
        s.vx = s.vy = s.vz = s.yaw_rate = s.roll = s.pitch = 0.0
        s.drift_x = s.drift_y = s.estimate_error_x = s.estimate_error_y = 0.0
        self.state = FlightState.LANDED
        self._link.clear()
        c = self._cobot.pose
        spec = self._cobot.world.cobot
        dx, dy = s.x - c.x, s.y - c.y
        error = math.hypot(dx, dy)
        if surface > 0.0:
            cos, sin = math.cos(c.theta), math.sin(c.theta)
            local = (cos * dx + sin * dy, -sin * dx + cos * dy)
            half = spec.pad.size_m / 2
            on_pad = abs(local[0]) <= half and abs(local[1]) <= half
            self._riding = (local[0], local[1], math.remainder(s.yaw - c.theta, math.tau))
            self.landing = LandingResult("cobot", on_pad, error, s.x, s.y, now)
        else:
            self._riding = None
            self.landing = LandingResult("floor", False, error, s.x, s.y, now)

    def _follow_cobot(self) -> None:
        if self._riding is None:
            return
        c = self._cobot.pose
        lx, ly, lyaw = self._riding
        cos, sin = math.cos(c.theta), math.sin(c.theta)
        self.s.x = c.x + cos * lx - sin * ly
        self.s.y = c.y + sin * lx + cos * ly
        self.s.yaw = math.remainder(c.theta + lyaw, math.tau)
        self.s.z = self._cobot.world.cobot.deck_height_m + LEG_HEIGHT_M

    def body_velocity(self) -> tuple[float, float]:
        gx, gy = self.s.ground_velocity
        if self.state == FlightState.LANDED:
            return 0.0, 0.0
        c, sn = math.cos(self.s.yaw), math.sin(self.s.yaw)
        return c * gx + sn * gy, -sn * gx + c * gy

    def camera_pose(self) -> CameraPose:
        s = self.s
        return CameraPose(s.x, s.y, s.z, s.yaw, s.pitch, s.roll)

    def _record(self) -> None:
        now = self._now()
        self._history.append(PoseSample(now, self.camera_pose(), self.body_velocity(), self._cobot.pose))
        while len(self._history) > 2 and self._history[1].stamp_ns <= now - self._history_ns:
            self._history.popleft()

    def _sample_at(self, stamp_ns: int) -> PoseSample:
        """The newest pose at or before `stamp_ns` (the oldest kept when none is). Scanned
        from the newest end: the video delay is a fraction of the second kept."""
        for sample in reversed(self._history):
            if sample.stamp_ns <= stamp_ns:
                return sample
        return self._history[0]

    def _navdata(self) -> NavData:
        nav = self.profile.navdata
        wire = self.state_string
        n = self._nav_rng.standard_normal(3)
        s = self.s
        altitude = s.z - self.surface_height(s.x, s.y)
        if self.state != FlightState.LANDED:
            altitude += nav.altitude_sigma_m * n[0]
        velocity = None
        velocity_sigma = nav.velocity_sigma_mps if wire is None else wire.velocity_sigma(nav.velocity_sigma_mps)
        if nav.has_velocity:
            fwd, left = self.body_velocity()
            if self.state != FlightState.LANDED:
                # The firmware's optical-flow estimate: its slow error (the one the hover
                # holds at zero) plus white noise.
                c, sn = math.cos(s.yaw), math.sin(s.yaw)
                fwd += c * s.estimate_error_x + sn * s.estimate_error_y
                left += -sn * s.estimate_error_x + c * s.estimate_error_y
                fwd += velocity_sigma * n[1]
                left += velocity_sigma * n[2]
            velocity = (fwd, left)
        attitude = (s.roll, s.pitch, s.yaw)
        if self._attitude is not None:
            attitude = self._attitude.estimate(*attitude)   # the firmware's estimate, not the state
        if wire is None:
            return NavData(altitude_m=max(0.0, altitude), battery_pct=self.battery_pct, state=self.state,
                           velocity=velocity, attitude=attitude)
        if velocity is not None:
            firmware_yaw = self._attitude.firmware_yaw if self._attitude is not None else s.yaw
            velocity = wire.velocity(*velocity, firmware_yaw, attitude[2])
        return wire.packet(self._now(), NavData(
            altitude_m=wire.altitude(max(0.0, altitude)), battery_pct=wire.battery(self.battery_pct),
            state=self.state, velocity=velocity, attitude=attitude))
