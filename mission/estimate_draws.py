"""What each trial of a sweep drew from the estimate-noise models, beside its result:
`python -m mission.estimate_draws runs/SWEEP/trials.csv [--noise real] [--profile ardrone2]`;
`python -m mission.estimate_draws --heading-growth ardrone_v2 ardrone_v3` tabulates how each
model's yaw error grows over a long mission.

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
import sys
import time
from pathlib import Path

import numpy as np

from mission.sweep import versions
from robots.profiles import load_profile
from robots.sim.estimates import AttitudeEstimate, Estimates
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


GROWTH_TIMES_S = (20.0, 60.0, 300.0, 600.0)


def heading_growth(profile_name: str, model_name: str, seeds: int, times_s=GROWTH_TIMES_S,
                   dt: float = 1 / 120) -> dict[float, tuple[float, float]]:
    """The yaw estimate's error, |error - its value at power-on| in deg, after each of
    times_s, over `seeds` draws of the named model (seeds 0..seeds-1, stepped at dt as the
    physics steps): {time: (median, p95)}. The model alone, no flight."""
    model = load_profile(profile_name).estimation[model_name]
    errors: dict[float, list[float]] = {t: [] for t in times_s}
    for seed in range(seeds):
        est = AttitudeEstimate(model, np.random.default_rng(seed))
        start, steps = est.yaw_error, 0
        for t in sorted(times_s):
            while steps < round(t / dt):
                est.step(dt)
                steps += 1
            errors[t].append(abs(math.degrees(est.yaw_error - start)))
    return {t: (float(np.median(v)), float(np.percentile(v, 95))) for t, v in errors.items()}


def heading_growth_table(profile_name: str, models: list[str], seeds: int) -> str:
    """The growth of each model's yaw error as Markdown, headed by the command that wrote it."""
    command = (f"python -m mission.estimate_draws --heading-growth {' '.join(models)} --profile {profile_name} "
               f"--seeds {seeds}")
    lines = [f"<!-- written by: {command} at git {versions()['git']} on {time.strftime('%Y-%m-%d')} -->", "",
             f"| model ({profile_name}, {seeds} seeds; median / p95) | "
             + " | ".join(f"after {t:g} s" for t in GROWTH_TIMES_S) + " |",
             "|---|" + "---|" * len(GROWTH_TIMES_S)]
    for name in models:
        growth = heading_growth(profile_name, name, seeds)
        lines.append(f"| `{name}` | " + " | ".join(f"{m:.1f} / {p:.1f} deg" for m, p in growth.values()) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trials", type=Path, nargs="?", help="a sweep's trials.csv")
    parser.add_argument("--noise", default="real")
    parser.add_argument("--profile", default="ardrone2")
    parser.add_argument("--heading-growth", metavar="MODEL", nargs="+", default=None,
                        help="instead: the yaw error's median / p95 growth under these models (no trials)")
    parser.add_argument("--seeds", type=int, default=200, help="--heading-growth: draws per model")
    parser.add_argument("--out", type=Path, default=None, help="--heading-growth: write the table here")
    args = parser.parse_args(argv)
    if args.heading_growth:
        known = load_profile(args.profile).estimation
        unknown = [m for m in args.heading_growth if m not in known]
        if unknown:
            parser.error(f"--heading-growth {unknown[0]}: not an estimate model of {args.profile} "
                         f"(it has {', '.join(sorted(known))})")
        text = heading_growth_table(args.profile, args.heading_growth, args.seeds)
        if args.out is None:
            sys.stdout.write(text)
        else:
            args.out.write_text(text, encoding="utf-8")
        return
    if args.trials is None:
        parser.error("expected a sweep's trials.csv, or --heading-growth MODEL...")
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
