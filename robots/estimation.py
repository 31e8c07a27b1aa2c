"""The estimate-noise models of a platform profile (`estimation:`): what the drone's own
state estimate and the CoBot's localisation get wrong, and how far the mission's speed
model is from the airframe it flies.

A profile names its models (`estimation: {exact: ..., ardrone_v1: ...}`) and each noise
level selects one (`noise: {real: {estimation: ardrone_v1}}`), as levels select a drift
model. A model carries a `version`; its name and version go into every log's
`cosearch.run` metadata (mission.recording), so a log says which estimates it was flown
with. A model is never edited in place once logs name it: a changed model is a new name.
Profiles from before these models (the ones old logs attach) have no `estimation:`
section; they, and every level that names none, fly `exact`, today's perfect estimates.

The simulation of the models is robots.sim.estimates; this module is the data only."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from robots.schema import Fields

EXACT = "exact"   # the model of a level that names none: the simulator's state, unaltered


@dataclass(frozen=True)
class EstimateModel:
    """One estimate-noise model (every angle in rad, every time in s).

    Attitude (navdata roll and pitch): attitude_sigma_rad white noise per navdata sample;
    attitude_bias_rad: [min, max] of a per-flight bias on each axis (sign at random);
    attitude_quantum_rad: the resolution the state is sent at (0: continuous).
    Yaw (navdata yaw): the firmware integrates its gyro, whose residual bias
    (gyro_bias_rad_s: [min, max] of its magnitude at power-on) random-walks by
    gyro_bias_walk_rad_s per sqrt(s); yaw_sigma_rad white noise per sample; heading jumps
    (the magnetometer fusion pulled by indoor fields) come as a Poisson process of
    heading_jump_rate_per_s, each of a magnitude in heading_jump_rad, either sign.
    yaw_loop_on_gyro: the firmware's yaw loop holds the rate its gyro measures, so with a
    biased gyro the airframe truly turns at minus the bias while the estimate holds still
    (ardrone_v2); false (ardrone_v1) leaves the true heading still and puts
    the integrated bias in the report only.
    Bounded heading (ardrone_v3): the bias also wanders as a first-order Gauss-Markov
    process (stationary deviation gyro_bias_sigma_rad_s, correlation time
    gyro_bias_correlation_s) about its power-on draw, and the firmware fuses its
    magnetometer: the estimate relaxes toward the magnetic heading with time constant
    heading_fusion_s (0: the gyro alone, unbounded), the magnetometer reading the true
    heading with a slowly varying error (Gauss-Markov, magnetometer_sigma_rad,
    magnetometer_correlation_s); a heading jump is then a step of the estimate that the
    fusion pulls back out.
    CoBot (its reported pose): per stop an offset drawn afresh on each arrival
    (cobot_stop_sigma_m on x and y, cobot_stop_sigma_rad on the heading), plus a slowly
    varying error (Ornstein-Uhlenbeck of stationary deviation cobot_drift_sigma_m /
    cobot_drift_sigma_rad and correlation time cobot_drift_correlation_s).
    Speed: the airframe the simulator flies differs from the profile's dynamics (which the
    mission's SpeedModel is built from) by a per-mission relative error of deviation
    speed_gain_sigma on the velocity gain and speed_drag_sigma on the drag.
    The state string (what the platform's telemetry does to navdata on the way out, each 0:
    as the simulator has it): velocity_quantum_mps, the resolution the ground velocity is
    sent at on each axis of the profile's wire velocity frame (robots.conventions);
    velocity_sigma_mps, the white noise of the firmware's velocity estimate under this
    model, in place of the profile's navdata.velocity_sigma_mps (None: the profile's);
    altitude_quantum_m and altitude_floor_m, the resolution of the reported height and the
    least it reads; battery_quantum_pct, the resolution of the battery level;
    navdata_period_s, the interval between telemetry packets (navdata holds the latest)."""

    version: int = 1
    attitude_sigma_rad: float = 0.0
    attitude_bias_rad: tuple[float, float] = (0.0, 0.0)
    attitude_quantum_rad: float = 0.0
    yaw_sigma_rad: float = 0.0
    gyro_bias_rad_s: tuple[float, float] = (0.0, 0.0)
    gyro_bias_walk_rad_s: float = 0.0
    heading_jump_rate_per_s: float = 0.0
    heading_jump_rad: tuple[float, float] = (0.0, 0.0)
    yaw_loop_on_gyro: bool = False
    gyro_bias_sigma_rad_s: float = 0.0
    gyro_bias_correlation_s: float = 300.0
    heading_fusion_s: float = 0.0
    magnetometer_sigma_rad: float = 0.0
    magnetometer_correlation_s: float = 120.0
    cobot_stop_sigma_m: float = 0.0
    cobot_stop_sigma_rad: float = 0.0
    cobot_drift_sigma_m: float = 0.0
    cobot_drift_sigma_rad: float = 0.0
    cobot_drift_correlation_s: float = 10.0
    speed_gain_sigma: float = 0.0
    speed_drag_sigma: float = 0.0
    velocity_quantum_mps: float = 0.0
    velocity_sigma_mps: float | None = None
    altitude_quantum_m: float = 0.0
    altitude_floor_m: float = 0.0
    battery_quantum_pct: float = 0.0
    navdata_period_s: float = 0.0

    @property
    def attitude_exact(self) -> bool:
        """Does navdata report the simulator's attitude unaltered?"""
        return (self.attitude_sigma_rad == 0 and self.attitude_bias_rad == (0.0, 0.0)
                and self.attitude_quantum_rad == 0 and self.yaw_sigma_rad == 0
                and self.gyro_bias_rad_s == (0.0, 0.0) and self.gyro_bias_walk_rad_s == 0
                and self.heading_jump_rate_per_s == 0 and self.gyro_bias_sigma_rad_s == 0
                and self.magnetometer_sigma_rad == 0)

    @property
    def fused_heading(self) -> bool:
        """Does the yaw estimate fuse a magnetometer (bounded), or integrate the gyro alone?"""
        return self.heading_fusion_s > 0

    @property
    def cobot_exact(self) -> bool:
        return (self.cobot_stop_sigma_m == 0 and self.cobot_stop_sigma_rad == 0
                and self.cobot_drift_sigma_m == 0 and self.cobot_drift_sigma_rad == 0)

    @property
    def speed_exact(self) -> bool:
        return self.speed_gain_sigma == 0 and self.speed_drag_sigma == 0

    @property
    def navdata_exact(self) -> bool:
        """Does navdata carry the simulator's velocity, altitude and battery as it has them?"""
        return (self.velocity_quantum_mps == 0 and self.velocity_sigma_mps is None
                and self.altitude_quantum_m == 0 and self.altitude_floor_m == 0
                and self.battery_quantum_pct == 0 and self.navdata_period_s == 0)

    @property
    def exact(self) -> bool:
        """No estimate differs from the truth: the simulator runs as before these models."""
        return self.attitude_exact and self.cobot_exact and self.speed_exact and self.navdata_exact


# Each field's upper bound: far above any plausible value, so only a slip (a unit
# mix-up, degrees for radians) is refused.
_NUMBERS = {"attitude_sigma_rad": 0.2, "attitude_quantum_rad": 0.2, "yaw_sigma_rad": 0.2,
            "gyro_bias_walk_rad_s": 0.1, "heading_jump_rate_per_s": 1.0,
            "gyro_bias_sigma_rad_s": 0.1, "heading_fusion_s": 3600, "magnetometer_sigma_rad": 0.5,
            "cobot_stop_sigma_m": 1.0, "cobot_stop_sigma_rad": 0.5, "cobot_drift_sigma_m": 1.0,
            "cobot_drift_sigma_rad": 0.5, "speed_gain_sigma": 0.5, "speed_drag_sigma": 0.5,
            # the state string: a cm/s or mm slip for m, or ms for s, lands far above these
            "velocity_quantum_mps": 1.0, "altitude_quantum_m": 0.5, "altitude_floor_m": 1.0,
            "battery_quantum_pct": 10.0, "navdata_period_s": 1.0}
_RANGES = {"attitude_bias_rad": 0.2, "gyro_bias_rad_s": 0.1, "heading_jump_rad": math.pi}


def parse_estimation(models: Fields) -> dict[str, EstimateModel]:
    """The `estimation:` section: named models, each field checked (ConfigError: one
    sentence naming the file and field). `exact` is always defined; a profile may not
    redefine it to something inexact."""
    out = {EXACT: EstimateModel()}
    if not isinstance(models.data, dict):
        raise models.error("expected a mapping of estimate-model names to models")
    for name in models.data:
        if not isinstance(name, str):
            raise models.error(f"estimate model names must be strings, got {name!r}")
        f = models.sub(name)
        values: dict = {"version": f.integer("version", lo=1, hi=1_000_000)}
        for key in (fl.name for fl in fields(EstimateModel)):
            if key in _NUMBERS:
                values[key] = f.number(key, 0.0, lo=0, hi=_NUMBERS[key])
            elif key in _RANGES:
                values[key] = f.range(key, [0.0, 0.0], lo=0, hi=_RANGES[key])
        loop = f.raw("yaw_loop_on_gyro", False)
        if not isinstance(loop, bool):
            raise f.error("expected true or false", "yaw_loop_on_gyro")
        values["yaw_loop_on_gyro"] = loop
        values["cobot_drift_correlation_s"] = f.number("cobot_drift_correlation_s", 10.0, lo=0.1, hi=3600)
        for key, default in (("gyro_bias_correlation_s", 300.0), ("magnetometer_correlation_s", 120.0)):
            values[key] = f.number(key, default, lo=1.0, hi=100_000)
        if values["magnetometer_sigma_rad"] > 0 and values["heading_fusion_s"] == 0:
            raise f.error("a magnetometer error needs heading_fusion_s > 0 (the time constant the "
                          "estimate relaxes toward the magnetic heading with)", "magnetometer_sigma_rad")
        if f.has("velocity_sigma_mps"):     # absent: the profile's navdata.velocity_sigma_mps
            values["velocity_sigma_mps"] = f.number("velocity_sigma_mps", lo=0, hi=0.5)
        f.reject_unknown()
        model = EstimateModel(**values)
        if name == EXACT and not model.exact:
            raise f.error(f"the model named {EXACT!r} must leave every estimate exact (all its noise 0)")
        out[name] = model
    return out
