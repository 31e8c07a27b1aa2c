"""The simulation of robots.estimation's models: what the drone's navdata attitude, the
CoBot's reported pose and the mission's speed model get wrong.

Each model draws from its own generator (robots.sim.simulator spawns one child of the
mission seed per model), and draws the same count of numbers every step whatever happens,
so a seed gives the same bytes and one model never shifts another's draws. A model that
is exact is never built: the simulator then runs exactly as it did before these models."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robots.estimation import EstimateModel
from robots.interfaces import NavData, Pose2D
from robots.profiles import Dynamics


def _signed(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """A magnitude uniform in bounds, either sign."""
    lo, hi = bounds
    magnitude = lo + (hi - lo) * rng.random()
    return magnitude if rng.random() < 0.5 else -magnitude


def _gauss_markov(value: float, sigma: float, correlation_s: float, dt: float, n: float) -> float:
    """One exact step of a first-order Gauss-Markov process of stationary deviation sigma."""
    a = math.exp(-dt / correlation_s)
    return value * a + sigma * math.sqrt(1.0 - a * a) * n


def _quantise(value: float, quantum: float) -> float:
    return round(value / quantum) * quantum if quantum > 0 else value


class AttitudeEstimate:
    """The firmware's attitude estimate: roll and pitch with white noise and a per-flight
    bias; yaw by integrating a gyro whose residual bias random-walks (or wanders about its
    power-on value), with white noise and now and then a heading jump, and, where the
    model fuses a magnetometer, pulled toward the magnetic heading so its error stays
    bounded. `step(dt)` advances it with the physics (the gyro integrates whether the
    drone flies or rides the CoBot); `estimate(...)` turns the true attitude into what
    navdata reports."""

    def __init__(self, model: EstimateModel, rng: np.random.Generator) -> None:
        self.model = model
        self._rng = rng
        # Per-flight draws first, in a fixed order.
        self.tilt_bias = (_signed(rng, model.attitude_bias_rad), _signed(rng, model.attitude_bias_rad))
        self._walked_bias = _signed(rng, model.gyro_bias_rad_s)   # power-on draw plus the random walk
        self.bias_wander = 0.0      # the Gauss-Markov part of the bias, rad/s
        # rad; the magnetometer reads the true heading plus this. A fused estimate starts
        # where the magnetometer points (its stationary draw), a gyro-only one at zero.
        self.magnetometer_error = (model.magnetometer_sigma_rad * float(rng.standard_normal())
                                   if model.fused_heading else 0.0)
        self.yaw_error = self.magnetometer_error   # the estimate's yaw minus the true yaw, rad
        self.jumps = 0
        self.firmware_yaw: float | None = None   # the latest estimate's yaw before quantisation

    @property
    def gyro_bias(self) -> float:
        """The gyro's bias now, rad/s (the yaw loop holds against it)."""
        return self._walked_bias + self.bias_wander

    def step(self, dt: float) -> None:
        m = self.model
        u1, u2, jump_u, jump_size, jump_sign = self._rng.random(5)
        # Rate random walk: the bias moves by walk * sqrt(dt) * N(0, 1) per step
        # (Box-Muller, so the count of draws per step stays fixed).
        gauss = math.sqrt(-2.0 * math.log(max(u1, 1e-300))) * math.cos(2.0 * math.pi * u2)
        self._walked_bias += m.gyro_bias_walk_rad_s * math.sqrt(dt) * gauss
        if m.fused_heading:
            # Two more draws a step, for this model's two Gauss-Markov processes only (the
            # gyro-only models keep the draw count their logs were flown with).
            bias_n, magnetometer_n = self._rng.standard_normal(2)
            self.bias_wander = _gauss_markov(self.bias_wander, m.gyro_bias_sigma_rad_s,
                                             m.gyro_bias_correlation_s, dt, bias_n)
            self.magnetometer_error = _gauss_markov(self.magnetometer_error, m.magnetometer_sigma_rad,
                                                    m.magnetometer_correlation_s, dt, magnetometer_n)
            # d(estimate)/dt = gyro - (estimate - magnetic) / tau, so the error relaxes
            # toward the magnetometer's while the bias pushes it away.
            self.yaw_error += (self.gyro_bias - (self.yaw_error - self.magnetometer_error) / m.heading_fusion_s) * dt
        else:
            self.yaw_error += self.gyro_bias * dt
        # Poisson jumps: at most one per physics step (dt is 1/120 s, rates are per minute).
        if jump_u < m.heading_jump_rate_per_s * dt:
            lo, hi = m.heading_jump_rad
            magnitude = lo + (hi - lo) * jump_size
            # A step of the estimate; under a fused heading it relaxes back out over
            # heading_fusion_s, the magnetometer's own error staying at its precision.
            self.yaw_error += magnitude if jump_sign < 0.5 else -magnitude
            self.jumps += 1

    def estimate(self, roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
        """What navdata reports for the true (roll, pitch, yaw), rad."""
        m = self.model
        n = self._rng.standard_normal(3)
        q = m.attitude_quantum_rad
        # The firmware's own yaw, which it turns its velocity estimate by (StateString).
        self.firmware_yaw = math.remainder(yaw + self.yaw_error + m.yaw_sigma_rad * n[2], math.tau)
        return (_quantise(roll + self.tilt_bias[0] + m.attitude_sigma_rad * n[0], q),
                _quantise(pitch + self.tilt_bias[1] + m.attitude_sigma_rad * n[1], q),
                _quantise(self.firmware_yaw, q))


class LocalisationError:
    """The CoBot's localisation error: an offset drawn afresh at each stop (its estimate
    settles somewhere new each time it arrives) plus a slowly varying Ornstein-Uhlenbeck
    error, on x, y and heading. `step(dt, arrived)` is called every physics step."""

    def __init__(self, model: EstimateModel, rng: np.random.Generator) -> None:
        self.model = model
        self._rng = rng
        self.stop_offset = self._stop_draw()          # it starts at a stop
        self.slow = tuple(self._stationary())
        self.stops = 1

    def _stop_draw(self) -> tuple[float, float, float]:
        m = self.model
        n = self._rng.standard_normal(3)
        return (m.cobot_stop_sigma_m * n[0], m.cobot_stop_sigma_m * n[1], m.cobot_stop_sigma_rad * n[2])

    def _stationary(self) -> np.ndarray:
        m = self.model
        return self._rng.standard_normal(3) * np.array([m.cobot_drift_sigma_m, m.cobot_drift_sigma_m,
                                                         m.cobot_drift_sigma_rad])

    def step(self, dt: float, arrived: bool) -> None:
        m = self.model
        a = math.exp(-dt / m.cobot_drift_correlation_s)
        fresh = self._stationary()
        self.slow = tuple(float(s * a + f * math.sqrt(1.0 - a * a)) for s, f in zip(self.slow, fresh))
        if arrived:
            self.stop_offset = self._stop_draw()
            self.stops += 1

    @property
    def error(self) -> tuple[float, float, float]:
        return tuple(o + s for o, s in zip(self.stop_offset, self.slow))   # type: ignore[return-value]

    def apply(self, pose: Pose2D) -> Pose2D:
        """The pose the CoBot reports when it truly stands at `pose`."""
        dx, dy, dtheta = self.error
        return Pose2D(pose.x + dx, pose.y + dy, math.remainder(pose.theta + dtheta, math.tau))


@dataclass(frozen=True)
class AirframeTruth:
    """The airframe the simulator flies: the profile's dynamics with the velocity gain and
    drag off by a per-mission relative error (the mission's SpeedModel keeps the profile's)."""

    dynamics: Dynamics
    gain_scale: float
    drag_scale: float

    @classmethod
    def draw(cls, dynamics: Dynamics, model: EstimateModel, rng: np.random.Generator) -> "AirframeTruth":
        n = rng.standard_normal(2)
        # Clipped at 3 sigma so a scale never reaches zero or flips a sign.
        gain = 1.0 + model.speed_gain_sigma * float(np.clip(n[0], -3.0, 3.0))
        drag = 1.0 + model.speed_drag_sigma * float(np.clip(n[1], -3.0, 3.0))
        return cls(dataclasses.replace(dynamics, velocity_gain_mps=dynamics.velocity_gain_mps * gain,
                                       velocity_drag_per_s=dynamics.velocity_drag_per_s * drag), gain, drag)


@dataclass
class StateString:
    """What the platform's telemetry does to navdata on its way out: the resolution each
    value is sent at (the Tello's state string is whole dm/s, cm, % and degrees) and, in
    SimDrone, the rate it is sent at. A real backend (robots/tello/state.py) hands the
    mission these same quanta: velocity = whole wire units turned into the body by the
    whole-degree yaw, altitude = whole cm of the ToF.

    heading0: the wire velocity is along the heading at power-on (the profile's
    conventions.velocity_frame), so it is quantised in that frame, after the firmware
    turned it by its own yaw, and turned back into the body by the reported yaw, as the
    backend does; yaw0: the simulated drone's heading at power-on (world, rad)."""

    model: EstimateModel
    heading0: bool
    yaw0: float
    _packet: NavData | None = None        # the latest packet sent
    _due_ns: int | None = None            # when the next one is

    def velocity_sigma(self, profile_sigma: float) -> float:
        """The white noise of the velocity estimate: the model's, else the profile's."""
        sigma = self.model.velocity_sigma_mps
        return profile_sigma if sigma is None else sigma

    def velocity(self, forward: float, left: float, firmware_yaw: float,
                 reported_yaw: float) -> tuple[float, float]:
        q = self.model.velocity_quantum_mps
        if q <= 0:
            return forward, left
        if not self.heading0:
            return _quantise(forward, q), _quantise(left, q)
        a = firmware_yaw - self.yaw0
        c, s = math.cos(a), math.sin(a)
        ahead, side = _quantise(c * forward - s * left, q), _quantise(s * forward + c * left, q)
        b = reported_yaw - self.yaw0
        c, s = math.cos(b), math.sin(b)
        return c * ahead + s * side, -s * ahead + c * side

    def altitude(self, altitude_m: float) -> float:
        m = self.model
        return max(m.altitude_floor_m, _quantise(altitude_m, m.altitude_quantum_m))

    def battery(self, battery_pct: float) -> float:
        return _quantise(battery_pct, self.model.battery_quantum_pct)

    def packet(self, now_ns: int, fresh: NavData) -> NavData:
        """What the backend holds at now_ns: a new packet every navdata_period_s (on a fixed
        schedule from the first), the one before in between. The caller draws everything
        every tick all the same, so the rate never shifts a draw. The flight state is the
        backend's own inference, not the packet's, so it is always the current one."""
        period_ns = int(round(self.model.navdata_period_s * 1e9))
        if period_ns <= 0:
            return fresh
        # 1 us of slack: tick n is at n * 1e9 // rate, which may fall a hair before the period
        if self._packet is None or self._due_ns is None or now_ns >= self._due_ns - 1000:
            self._packet = fresh
            self._due_ns = (now_ns if self._due_ns is None else self._due_ns) + period_ns
            while self._due_ns <= now_ns:       # ticks skipped: the schedule goes on
                self._due_ns += period_ns
        return dataclasses.replace(self._packet, state=fresh.state)


@dataclass
class Estimates:
    """The models a simulation runs (None where its model is exact), and the record of
    what they drew that goes into a log's metadata."""

    name: str
    model: EstimateModel
    attitude: AttitudeEstimate | None
    localisation: LocalisationError | None
    airframe: AirframeTruth | None

    @classmethod
    def build(cls, name: str, model: EstimateModel, dynamics: Dynamics,
              rngs: tuple[np.random.Generator, np.random.Generator, np.random.Generator]) -> "Estimates":
        attitude_rng, cobot_rng, speed_rng = rngs
        return cls(name, model,
                   None if model.attitude_exact else AttitudeEstimate(model, attitude_rng),
                   None if model.cobot_exact else LocalisationError(model, cobot_rng),
                   None if model.speed_exact else AirframeTruth.draw(dynamics, model, speed_rng))

    def describe(self) -> dict:
        """For the log's metadata: the model and what this mission drew of it."""
        out: dict = {"model": self.name, "version": self.model.version}
        if self.airframe is not None:
            out["gain_scale"] = self.airframe.gain_scale
            out["drag_scale"] = self.airframe.drag_scale
        if self.attitude is not None:
            out["gyro_bias_rad_s"] = self.attitude.gyro_bias
            out["tilt_bias_rad"] = list(self.attitude.tilt_bias)
        return out
