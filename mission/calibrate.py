"""Fit the calibrated drift model to the paper's task 2: `python -m mission.calibrate`.

The structure of the drift is the firmware's (robots.sim.dynamics): a disturbance acts in
commanded flight, the hover holds the optical-flow estimate so only the estimator's error
drifts in hover, and the take-off moves the drone a little. One free magnitude is fitted,
the disturbance's scale s (m/s): the Ornstein-Uhlenbeck sigma is drawn per flight from
[s/2, s], the constant bias from [0, 2s/3] and the estimator's error sigma from [s/4, s/2]
(the estimator drifts less than the air moves the drone); for each s in the grid and each
correlation range, the paper's task 2 (its protocol, tree `paper_forward_search`, its
controller, configs/paper.yaml) is flown over the same 20 seeds, and the score is

    ((mean - 9.40) / 0.82)^2 + ((sd - 0.82) / 0.82)^2

on the whole-second clock (mission.sweep.paper_clock). Task 3 is not looked at: it is the
held-out check. With `--out DIR` the candidates' profiles, configs and sweep folders are
kept in DIR beside `calibration.json` (which folder is which scale), which
`python -m mission.results_tables drift_fit --runs DIR` makes docs/results/drift_fit.md of.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tempfile
from importlib import resources
from pathlib import Path

import yaml

from mission.sweep import PAPER_CONFIG, SweepSpec, run_sweep
from mission.sweep_report import PAPER_RESULTS

from robots.schema import load_yaml

GRID_S = (0.005, 0.01, 0.02, 0.03)
CORRELATIONS = ((2.0, 5.0),)
CALIBRATION = "calibration.json"     # in --out: the fit's trials, seed and one entry per candidate


def drift_model(scale: float, correlation: tuple[float, float], base: dict) -> dict:
    """The calibrated drift model for one disturbance scale (module docstring)."""
    model = copy.deepcopy(base)
    model.update(sigma_mps=[scale / 2, scale], bias_mps=[0.0, round(2 * scale / 3, 6)],
                 correlation_s=list(correlation), estimator_sigma_mps=[scale / 4, scale / 2],
                 estimator_correlation_s=list(correlation))
    return model


def score(mean: float, sd: float) -> float:
    paper = PAPER_RESULTS["forward"]
    return ((mean - paper["mean_s"]) / paper["sd_s"]) ** 2 + ((sd - paper["sd_s"]) / paper["sd_s"]) ** 2


def evaluate(scale: float, correlation: tuple[float, float], trials: int, seed: int, jobs: int,
             folder: Path) -> dict:
    profile = load_yaml(Path(str(resources.files("robots") / "platforms" / "ardrone2.yaml")))
    profile["drift"]["calibrated"] = drift_model(scale, correlation, profile["drift"]["calibrated"])
    tag = f"s{scale:g}-c{correlation[0]:g}-{correlation[1]:g}"
    profile_path = folder / f"ardrone2-{tag}.yaml"
    profile_path.write_text(yaml.safe_dump(profile, sort_keys=False))
    config = load_yaml(PAPER_CONFIG)
    config["profile"] = str(profile_path)
    config_path = folder / f"paper-{tag}.yaml"
    config_path.write_text(yaml.safe_dump(config, sort_keys=False))
    result = run_sweep(SweepSpec("paper-forward", trials=trials, seed=seed, controller="paper",
                                 config=str(config_path), keep_logs="none"), folder / tag, jobs=jobs)
    clock, exact = result.summary["paper_clock_s"], result.summary["paper_time_s"]
    return {"scale": scale, "correlation": correlation, "folder": tag, "successes": result.summary["successes"],
            "clock_mean": clock["mean"], "clock_sd": clock["sd"], "exact_mean": exact["mean"],
            "exact_sd": exact["sd"], "score": score(clock["mean"], clock["sd"]) if clock["n"] else float("inf")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mission.calibrate", description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--scales", type=float, nargs="+", default=list(GRID_S))
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the candidates' sweeps here, with calibration.json (default: a temporary folder)")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="cosearch-calibrate-") as tmp:
        folder = args.out if args.out is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for correlation in CORRELATIONS:
            for scale in args.scales:
                row = evaluate(scale, correlation, args.trials, args.seed, args.jobs, folder)
                rows.append(row)
                (folder / CALIBRATION).write_text(json.dumps(
                    {"trials": args.trials, "seed": args.seed, "candidates": rows}, indent=2) + "\n")
                print(f"s={row['scale']:<6g} corr={row['correlation']} {row['successes']}/{args.trials} "
                      f"clock {row['clock_mean']:.2f} sd {row['clock_sd']:.2f}  exact {row['exact_mean']:.2f} "
                      f"sd {row['exact_sd']:.2f}  score {row['score']:.2f}", flush=True)
    best = min(rows, key=lambda r: r["score"])
    print(f"best: s={best['scale']:g}, correlation {best['correlation']} (score {best['score']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
