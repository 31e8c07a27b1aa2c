"""What each trial of a sweep drew from the estimate-noise models, beside its result:
`python -m mission.estimate_draws runs/SWEEP/trials.csv [--noise real] [--profile ardrone2]`.

The models' streams depend on the trial seed only (robots.sim.simulator spawns them), and
the gyro model runs whatever the drone does, so they are re-drawn here without flying:
the airframe's gain and drag scales, the yaw estimate's error at the sighting and at the
end of the flight (relative to take-off at t = 0, where the paper-protocol trees take
off), the heading jumps. It prints each draw's correlation with the trial's time and the
slowest trials: a correlation, not a controlled attribution (that needs re-flights with
one model off)."""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from robots.profiles import load_profile
from robots.sim.estimates import Estimates
from robots.sim.simulator import AIRFRAME_STREAM, ATTITUDE_STREAM, LOCALISATION_STREAM, PHYSICS_SUBSTEPS, SimClock


def trial_draws(seed: int, profile_name: str, noise: str, times_s: tuple[float, float]) -> dict:
    """The draws of one trial seed: scales, yaw error (deg) at each of `times_s`, jumps."""
    profile = load_profile(profile_name)
    level = profile.noise_level(noise)
    children = np.random.SeedSequence(seed).spawn(AIRFRAME_STREAM + 1)
    rngs = tuple(np.random.default_rng(children[i]) for i in (ATTITUDE_STREAM, LOCALISATION_STREAM, AIRFRAME_STREAM))
    est = Estimates.build(level.estimation, profile.estimate_model_for(level), profile.dynamics, rngs)
    out = {"gain_scale": est.airframe.gain_scale if est.airframe else 1.0,
           "drag_scale": est.airframe.drag_scale if est.airframe else 1.0}
    attitude = est.attitude
    if attitude is None:
        return {**out, "yaw_at_1_deg": 0.0, "yaw_at_2_deg": 0.0, "jumps": 0}
    # The simulator's physics sub-steps, to the nanosecond, as Simulation.step takes them.
    clock = SimClock(profile.camera.frame_rate)
    marks = sorted(times_s)
    errors = []
    start_error = attitude.yaw_error       # a fused estimate starts off by its magnetometer's
    while marks:
        start, end = clock.now_ns, clock.time_of(clock.tick + 1)
        for i in range(1, PHYSICS_SUBSTEPS + 1):
            t = start + (end - start) * i // PHYSICS_SUBSTEPS
            attitude.step((t - clock.now_ns) * 1e-9)
            clock.now_ns = t
        clock.tick += 1
        while marks and clock.now_ns >= marks[0] * 1e9:
            errors.append(math.degrees(attitude.yaw_error - start_error))
            marks.pop(0)
    return {**out, "yaw_at_1_deg": errors[0], "yaw_at_2_deg": errors[1], "jumps": attitude.jumps}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trials", type=Path)
    parser.add_argument("--noise", default="real")
    parser.add_argument("--profile", default="ardrone2")
    args = parser.parse_args(argv)
    rows = [r for r in csv.DictReader(args.trials.open()) if r["paper_time_s"]]
    table = []
    for r in rows:
        seen, total = float(r["target_seen_s"] or 0.0), float(r["mission_time_s"])
        draws = trial_draws(int(r["seed"]), args.profile, args.noise, (seen, total))
        table.append((float(r["paper_time_s"]), float(r["landing_error_m"] or "nan"), draws))
    times = np.array([t for t, _, _ in table])
    print(f"{len(table)} trials of {args.trials}")
    for key in ("gain_scale", "drag_scale", "yaw_at_1_deg", "yaw_at_2_deg", "jumps"):
        values = np.array([d[key] for _, _, d in table], dtype=float)
        label = {"yaw_at_1_deg": "yaw error at the sighting", "yaw_at_2_deg": "yaw error at the end"}.get(key, key)
        print(f"  corr(time, {label}) {np.corrcoef(times, values)[0, 1]:+.2f}, "
              f"with its size {np.corrcoef(times, np.abs(values))[0, 1]:+.2f}")
    print("slowest: time s, landing cm, gain, drag, yaw at sighting / end (deg), jumps")
    for t, landing, d in sorted(table, key=lambda row: row[0])[-10:]:
        print(f"  {t:6.2f} {landing * 100:5.1f}  {d['gain_scale']:.3f} {d['drag_scale']:.3f}  "
              f"{d['yaw_at_1_deg']:+.2f} / {d['yaw_at_2_deg']:+.2f}  {d['jumps']}")


if __name__ == "__main__":
    main()
