"""The figure tables of docs/results/ that no sweep writes itself, written from the sweeps'
folders (or, for the numerics, by running what they measure):

    python -m mission.results_tables NAME --runs DIR --out docs/results/NAME.md

Each table is Markdown whose first line is an HTML comment naming this command, the git
commit and date it ran at, and the sweep command (and commit) of every folder it read.
What each NAME reads under --runs (the folder names are fixed; each is what
`cosearch sweep ... --out DIR/<folder>` writes):

- statecharts: sweep-chart-X and sweep-tree-X for X in square, lawnmower, expanding_square
  (`--task mission/charts/X_chart.scxml` and `--task mission/trees/X_search.xml`, the same
  seeds): each chart beside the tree it mirrors.
- pattern_only: sweep-pattern-only (a tree file's object search, `--random-target`) and
  sweep-coverage-building (`--task object-search --random-target`), the second over the
  first's seeds.
- configs: configs-paper and configs-default (`--task cobot`, with
  `--config mission/configs/paper.yaml` and without).
- drift_fit: calibrate/, what `python -m mission.calibrate --out DIR/calibrate` keeps.
- cosearch_method: forward-return-improved (`--task forward-return --controller improved`).
- real_noise: every task under `--noise real` (the estimate-noise models): real-paper-centre,
  real-paper-forward, real-paper-forward-return (`--task paper-centre` etc.),
  real-forward-return-improved (`--task forward-return --controller improved`), real-cobot
  (`--task cobot`) and real-object-search (`--task object-search`), each with `--noise real`.
- portable_numerics: no sweep; the visual odometry's shifts over a log's frame pairs under
  every cell of mission.kernel_matrix (each in its own process), OpenCV's float32 phase
  correlation (before portable numerics) against the float64 one on baseline kernels.

The paper's table (`cosearch sweep --paper`), the fault table (`cosearch sweep --fault ...`),
the coverage table (`python -m mission.coverage_report`) and the plan (`cosearch plan`) are
written by those commands. Figures come from the sweeps' own summaries (mission.sweep's
statistics, mission.sweep_report's metrics); nothing here re-runs a trial.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from logs.reader import McapLog
from mission import object_sweep
from mission.calibrate import CALIBRATION, score
from mission.cli.common import positive_int
from mission.coverage_report import found_figures
from mission.kernel_matrix import cells as kernel_cells
from mission.sweep import SweepResult, load_sweep, versions
from mission.sweep_spec import PAPER_CONFIG
from perception import VisualOdometry
from robots.errors import CosearchError
from robots.profiles import load_profile

PROG = "python -m mission.results_tables"
CHARTS = ("square", "lawnmower", "expanding_square")
GOLDEN_LOG = Path(__file__).resolve().parent.parent / "tests" / "golden" / "cobot_search.mcap"
CONFIG_NAMES = {"paper.yaml": "`paper.yaml` (as published)", None: "default (odometry, principal point)"}


class ResultsError(CosearchError):
    """A table's input is missing or is not what the table reads; one sentence naming it."""


# ---------------------------------------------------------------- common pieces

def sweep_command(result: SweepResult) -> str:
    """The `cosearch sweep` command that flies this folder's trials (the options that change
    a figure: not --jobs, --keep-logs or --out), with the commit it ran at."""
    spec = result.spec
    parts = ["cosearch sweep", "--task", spec.task, "--trials", str(spec.trials), "--seed", str(spec.seed)]
    if spec.controller != "paper":
        parts += ["--controller", spec.controller]
    if spec.noise != "nominal":
        parts += ["--noise", spec.noise]
    for flag, value in (("--world", spec.world), ("--config", spec.config)):
        if value is not None:
            parts += [flag, value]
    parts += [f for f, on in (("--random-target", spec.random_target), ("--random-building", spec.random_building))
              if on]
    for fault in spec.faults:
        parts += ["--fault", fault]
    for leaves in spec.leaves:
        parts += ["--leaves", leaves]
    done = result.summary["trials_done"]
    stopped = f", stopped after {done} trials" if done < spec.trials else ""
    return " ".join(parts) + f" (git {result.versions.get('git', '?')}{stopped})"


def header(argv: list[str], sources: list[str]) -> str:
    """The table's first line: the command that wrote it, where and when, and its inputs."""
    command = " ".join([PROG, *map(shlex.quote, argv)])
    line = f"<!-- written by: {command} at git {versions()['git']} on {time.strftime('%Y-%m-%d')}"
    if sources:
        line += "; from: " + "; ".join(sources)
    return line + " -->"


def _folder(runs: Path, name: str, check: Callable[[SweepResult], str | None]) -> SweepResult:
    """runs/name read as a sweep, and `check`'s complaint (what it expected) as a ResultsError."""
    try:
        result = load_sweep(runs / name)
    except CosearchError as exc:
        raise ResultsError(str(exc)) from None
    complaint = check(result)
    if complaint:
        raise ResultsError(f"{runs / name}: a sweep of --task {result.spec.task}, expected {complaint}")
    return result


def _task_is(*tasks: str, **fields) -> Callable[[SweepResult], str | None]:
    """A check: the sweep's task (or a tree file's name) is one of `tasks` and its spec has `fields`."""
    def check(result: SweepResult) -> str | None:
        spec = result.spec
        wanted = " or ".join(f"--task {t}" for t in tasks) + "".join(
            f", {k.replace('_', ' ')} {v}" for k, v in fields.items())
        if spec.task not in tasks and Path(spec.task).name not in tasks:
            return wanted
        if any(getattr(spec, k) != v for k, v in fields.items()):
            return wanted
        return None
    return check


def _stat(result: SweepResult, key: str, field: str, scale: float = 1.0, digits: int = 1) -> str:
    value = result.summary[key][field]
    return "-" if value is None else f"{value * scale:.{digits}f}"


def _landed(result: SweepResult) -> int:
    return sum(1 for r in result.rows if r.get("landed_on_cobot") is True)


def _succeeded(result: SweepResult, bold: bool = False) -> str:
    text = f"{result.summary['successes']}/{result.summary['trials_done']}"
    return f"**{text}**" if bold else text


def _table(head: tuple[str, ...], rows: list[list[str]]) -> str:
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
                      *("| " + " | ".join(r) + " |" for r in rows)])


def _same_seeds(a: SweepResult, b: SweepResult) -> None:
    if a.summary["seeds"] != b.summary["seeds"]:
        raise ResultsError(f"{b.out}: flew other seeds than {a.out} (sweep seed {b.spec.seed}, "
                           f"{b.summary['trials_done']} trials there; {a.spec.seed}, {a.summary['trials_done']} "
                           "here); expected the same trials, to compare like with like")


# ---------------------------------------------------------------- the tables

def statecharts(runs: Path) -> tuple[str, list[str]]:
    """Each bundled mission chart beside the tree it mirrors, over the same seeds."""
    rows, sources = [], []
    for name in CHARTS:
        chart = _folder(runs, f"sweep-chart-{name}", _task_is(f"{name}_chart.scxml"))
        tree = _folder(runs, f"sweep-tree-{name}", _task_is(f"{name}_search.xml"))
        _same_seeds(chart, tree)
        for label, result in ((f"chart `{name}_chart`", chart), (f"its tree `{name}_search`", tree)):
            rows.append([label, _succeeded(result, bold=True), f"{_landed(result)}/{result.summary['trials_done']}",
                         f"{_stat(result, 'landing_error_m', 'median', 100)} / "
                         f"{_stat(result, 'landing_error_m', 'max', 100)}",
                         f"{_stat(result, 'mission_time_s', 'median')} / {_stat(result, 'mission_time_s', 'p95')}"])
            sources.append(sweep_command(result))
    head = ("mission", "found and landed", "on the CoBot", "landing from the pad centre median / max (cm)",
            "mission time median / p95 (s)")
    return _table(head, rows), sources


def _searches(result: SweepResult) -> str | None:
    if not result.spec.searches_objects or not result.spec.random_target:
        return "an object search with --random-target"
    return None


def pattern_only(runs: Path) -> tuple[str, list[str]]:
    """The pattern-only object search against the coverage search over the same targets."""
    pattern = _folder(runs, "sweep-pattern-only", _searches)
    coverage = _folder(runs, "sweep-coverage-building",
                       _task_is(object_sweep.TASK, random_target=True, world_name=pattern.spec.world_name))
    seeds = set(pattern.summary["seeds"])
    common = [r for r in coverage.rows if r["seed"] in seeds]
    if len(common) < len(seeds):
        raise ResultsError(f"{coverage.out}: has {len(common)} of the {len(seeds)} seeds of {pattern.out}; "
                           "expected every one (the same sweep seed, at least as many trials)")
    rows = []
    for label, result, trials in (("pattern-only", pattern, pattern.rows), ("coverage", coverage, common)):
        f = found_figures(trials)
        err, find = f["map_error_cm"], f["time_to_find_s"]
        rows.append([f"{label} (`{result.spec.task}`, git {result.versions.get('git', '?')})", str(len(trials)),
                     f"{len(f['right'])}/{len(f['placed'])}",
                     f"{np.median(find):.0f} / {np.percentile(find, 95):.0f}" if find else "-",
                     f"{np.median(err):.1f} / {np.percentile(err, 95):.1f}" if err else "-"])
    head = ("search", "trials", "found in the right room", "time to find, median / p95 (s)",
            "map error, median / p95 (cm)")
    return _table(head, rows), [sweep_command(pattern),
                                sweep_command(coverage) + f", its first {len(common)} trials"]


def configs(runs: Path) -> tuple[str, list[str]]:
    """The joint search under the paper's config and under the default, the same seeds."""
    paper = _folder(runs, "configs-paper", _task_is("cobot"))
    default = _folder(runs, "configs-default", _task_is("cobot", config=None))
    if paper.spec.config is None or Path(paper.spec.config).name != PAPER_CONFIG.name:
        raise ResultsError(f"{paper.out}: a sweep with --config {paper.spec.config}, expected --config "
                           f"mission/configs/{PAPER_CONFIG.name}")
    _same_seeds(paper, default)
    rows = []
    for result in (paper, default):
        name = Path(result.spec.config).name if result.spec.config else None
        rows.append([CONFIG_NAMES.get(name, f"`{name}`"), _succeeded(result),
                     f"{_landed(result)}/{result.summary['trials_done']}",
                     f"{_stat(result, 'landing_error_m', 'median', 100)} / "
                     f"{_stat(result, 'landing_error_m', 'max', 100)}",
                     _stat(result, "mission_time_s", "median")])
    head = ("config", "succeeded", "landed on the CoBot", "landing error median / max (cm)",
            "mission time median (s)")
    return _table(head, rows), [sweep_command(paper), sweep_command(default)]


def drift_fit(runs: Path) -> tuple[str, list[str]]:
    """The drift model's candidates and their scores against the paper's task 2."""
    folder = runs / "calibrate"
    try:
        fit = json.loads((folder / CALIBRATION).read_text(encoding="utf-8"))
        candidates = [(float(c["scale"]), c["folder"]) for c in fit["candidates"]]
    except OSError:
        raise ResultsError(f"{folder}: has no {CALIBRATION}; expected the folder python -m mission.calibrate "
                           "--out writes") from None
    except (ValueError, KeyError, TypeError):
        raise ResultsError(f"{folder / CALIBRATION}: not what python -m mission.calibrate --out writes") from None
    if not candidates:
        raise ResultsError(f"{folder / CALIBRATION}: lists no candidate; expected at least one scale")
    scored = []
    for scale, name in candidates:
        result = _folder(folder, name, _task_is("paper-forward", controller="paper"))
        clock = result.summary["paper_clock_s"]
        scored.append((scale, result, score(clock["mean"], clock["sd"]) if clock["n"] else math.inf))
    best = min(s for _, _, s in scored)
    rows = []
    for scale, result, s in scored:
        mark = "**" if s == best else ""
        rows.append([f"{mark}{scale:g}{mark}", _succeeded(result),
                     *(_stat(result, key, field, digits=2) for key in ("paper_clock_s", "paper_time_s")
                       for field in ("mean", "sd")),
                     f"{mark}{s:.2f}{mark}"])
    head = ("s (m/s)", "success", "clock mean (s)", "clock sd (s)", "exact mean (s)", "exact sd (s)", "score")
    scales = " ".join(f"{scale:g}" for scale, _, _ in scored)
    command = (f"python -m mission.calibrate --scales {scales} --trials {fit.get('trials')} --seed {fit.get('seed')} "
               f"--out {folder}")
    return _table(head, rows), [f"{command} (git {scored[0][1].versions.get('git', '?')})"]


def cosearch_method(runs: Path) -> tuple[str, list[str]]:
    """cosearch's own forward-return-land against the issue's targets."""
    r = _folder(runs, "forward-return-improved", _task_is("forward-return", controller="improved"))
    n = r.summary["trials_done"]
    exact = r.summary["paper_time_s"]
    clock = (f"{_stat(r, 'paper_time_s', 'mean', digits=2)} s (median {_stat(r, 'paper_time_s', 'median', digits=2)}, "
             f"min {_stat(r, 'paper_time_s', 'min', digits=2)}, max {_stat(r, 'paper_time_s', 'max', digits=2)}, "
             f"p95 {_stat(r, 'paper_time_s', 'p95', digits=2)})" if exact["n"] else "-")
    rows = [["succeeded", f"{n}/{n}", _succeeded(r)],
            ["paper clock, exact (forward leg start -> Land)", "<= 10 s mean", clock],
            ["spread", "sd <= 1 s", f"{_stat(r, 'paper_time_s', 'sd', digits=2)} s"],
            ["paper clock, whole seconds (as the paper's log stamped them)", "-",
             f"mean {_stat(r, 'paper_clock_s', 'mean', digits=2)} s, sd {_stat(r, 'paper_clock_s', 'sd', digits=2)} s"],
            ["landed on the CoBot", f"{n}/{n}", f"{_landed(r)}/{n}"],
            ["landing error on the pad", "p95 <= 5 cm",
             f"median {_stat(r, 'landing_error_m', 'median', 100)} cm, p95 {_stat(r, 'landing_error_m', 'p95', 100)} "
             f"cm, max {_stat(r, 'landing_error_m', 'max', 100)} cm"]]
    return _table(("", "the issue's target", "measured"), rows), [sweep_command(r)]


# (folder, task, controller, what it is, the time column, the target the issue or the paper sets)
REAL_NOISE_ROWS = (
    ("real-paper-centre", "paper-centre", "paper", "task 1, centre (the paper's method)", "paper_time_s",
     "the paper: 20/20, 0.70 s, sd 0.47"),
    ("real-paper-forward", "paper-forward", "paper", "task 2, forward (the paper's method)", "paper_time_s",
     "the paper: 20/20, 9.40 s, sd 0.82"),
    ("real-paper-forward-return", "paper-forward-return", "paper", "task 3, forward-return (the paper's method)",
     "paper_time_s", "the paper: 20/20, 16.25 s, sd 3.55"),
    ("real-forward-return-improved", "forward-return", "improved", "task 3 by cosearch's method", "paper_time_s",
     "every trial, <= 10 s, sd <= 1 s, landing p95 <= 5 cm"),
    ("real-cobot", "cobot", "paper", "cobot_search (office)", "mission_time_s", "every trial"),
    ("real-object-search", object_sweep.TASK, "paper", "object search (building)", "mission_time_s", "every trial"),
)


def _worst_block(result: SweepResult, size: int = 20) -> str:
    """The fewest successes in a block of `size` consecutive trials (the paper's 20)."""
    ok = [bool(r.get("success")) for r in result.rows]
    if len(ok) < size:
        return "-"
    return f"{min(sum(ok[i:i + size]) for i in range(0, len(ok) - size + 1, size))}/{size}"


def real_noise(runs: Path) -> tuple[str, list[str]]:
    """Every task under `--noise real`: success, time and landing against its target. A
    folder that is absent is a row saying so, not an error: the object search's trials
    take minutes each."""
    rows, sources = [], []
    for folder, task, controller, label, clock, target in REAL_NOISE_ROWS:
        if not (runs / folder).is_dir():
            rows.append([label, target, "not flown", "-", "-", "-", "-"])
            continue
        r = _folder(runs, folder, _task_is(task, controller=controller, noise="real"))
        t = r.summary[clock]
        time = (f"{_stat(r, clock, 'mean', digits=2)} s, sd {_stat(r, clock, 'sd', digits=2)} (median "
                f"{_stat(r, clock, 'median', digits=2)}, p95 {_stat(r, clock, 'p95', digits=2)}, max "
                f"{_stat(r, clock, 'max', digits=2)})" if t["n"] else "-")
        # Tasks 1 and 2 end over the target, not on the CoBot: no landing to speak of.
        lands = task not in ("paper-centre", "paper-forward")
        landing = (f"{_stat(r, 'landing_error_m', 'median', 100)} / {_stat(r, 'landing_error_m', 'p95', 100)} / "
                   f"{_stat(r, 'landing_error_m', 'max', 100)} cm" if lands and r.summary["landing_error_m"]["n"] else "-")
        if task == object_sweep.TASK:
            f = found_figures(r.rows)
            err = f["map_error_cm"]
            extra = (f"found in the right area {len(f['right'])}/{len(f['placed'])}; map error median "
                     f"{np.median(err):.1f}, max {max(err):.1f} cm" if err else
                     f"found in the right area {len(f['right'])}/{len(f['placed'])}")
            statuses = {}
            for row in r.rows:
                statuses[row["status"]] = statuses.get(row["status"], 0) + 1
            extra += "; " + ", ".join(f"{n} {s}" for s, n in sorted(statuses.items()))
        else:
            extra = f"landed on the CoBot {_landed(r)}/{r.summary['trials_done']}" if lands else "-"
        rows.append([f"{label}, git {r.versions.get('git', '?')}", target, _succeeded(r, bold=True),
                     _worst_block(r), time, landing, extra])
        sources.append(sweep_command(r))
    head = ("task", "target", "succeeded", "worst block of 20", "time, exact (the task's measure)",
            "landing error median / p95 / max", "also")
    return _table(head, rows), sources


def odometry_shifts(log: Path, frames: int | None = None) -> dict[str, list[list[float]]]:
    """The visual odometry's (du, dv) over the consecutive logged frames of `log` (the first
    `frames`), by the float32 path of before (portable=False) and the portable one."""
    camera = load_profile("ardrone2").camera
    methods = {"float32": VisualOdometry(camera.fx, camera.fy, camera.cx, camera.cy, portable=False),
               "float64": VisualOdometry(camera.fx, camera.fy, camera.cx, camera.cy, portable=True)}
    shifts: dict[str, list[list[float]]] = {name: [] for name in methods}
    seen = 0
    with McapLog(log) as reader:
        for tick in reader.ticks():
            if tick.frame is None or tick.frame_state != "logged":
                continue
            seen += 1
            for name, odometry in methods.items():
                step = odometry.update(tick.frame, 1.0)
                if seen > 1:
                    shifts[name].append([math.nan, math.nan] if step is None else [step.du, step.dv])
            if frames is not None and seen >= frames:
                break
    return shifts


def _shifts_in_cell(cell, log: Path, frames: int | None) -> dict[str, np.ndarray]:
    argv = [sys.executable, "-m", "mission.results_tables", "odometry-shifts", "--log", str(log)]
    if frames is not None:
        argv += ["--frames", str(frames)]
    proc = subprocess.run(argv, env=cell.environ(), capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        raise ResultsError(f"{log}: the odometry under cell {cell.name} failed: "
                           f"{(proc.stderr.strip().splitlines() or ['no message'])[-1]}")
    return {k: np.asarray(v, dtype=float) for k, v in json.loads(proc.stdout).items()}


def portable_numerics(log: Path, frames: int | None = None, only: list[str] | None = None) -> tuple[str, list[str]]:
    """How many of the odometry's shifts differ between the kernel cells, before and now."""
    if not log.is_file():
        raise ResultsError(f"{log}: no such log; expected an MCAP log of a flight (the golden cobot_search.mcap)")
    available = kernel_cells()
    chosen = [c for c in available if only is None or c.name in only]
    unknown = sorted(set(only or ()) - {c.name for c in available})
    if unknown or not any(c.name == "default" for c in chosen) or len(chosen) < 2:
        raise ResultsError(f"--cells {','.join(only or [])}: expected default and at least one other of "
                           f"{', '.join(c.name for c in available)}")
    shifts = {c.name: _shifts_in_cell(c, log, frames) for c in chosen}
    base = shifts["default"]
    pairs = len(base["float64"])
    rows = []
    for method, label in (("float32", "before: OpenCV's float32 `phaseCorrelate` on the CPU's kernels"),
                          ("float64", "now: float64 on the baseline kernels (`perception/odometry.py`)")):
        differing, largest, where = np.zeros(pairs, bool), 0.0, []
        for name, cell_shifts in shifts.items():
            if name == "default":
                continue
            a, b = base[method], cell_shifts[method]
            unequal = ~((a == b) | (np.isnan(a) & np.isnan(b))).all(axis=1)
            differing |= unequal
            if unequal.any():
                where.append(name)
                both = ~np.isnan(a) & ~np.isnan(b)
                largest = max(largest, float(np.abs(a - b)[both].max(initial=0.0)))
        share = f"{differing.mean():.0%}" if differing.any() else "0"
        cells_said = (f"{len(where)} of {len(shifts) - 1} cells: {', '.join(where)}" if where
                      else f"none of {len(shifts) - 1} cells: {', '.join(n for n in shifts if n != 'default')}")
        rows.append([label, f"{share} ({cells_said})", f"{largest:.1e} px" if largest else "0"])
    head = (f"visual odometry ({pairs} frame pairs of `{log.name}`)", "shifts differing from the default cell's",
            "largest difference")
    return _table(head, rows), [f"{pairs} frame pairs of {log.name}, each cell in its own process"]


# ---------------------------------------------------------------- the command

TABLES: dict[str, Callable[[Path], tuple[str, list[str]]]] = {
    "statecharts": statecharts, "pattern_only": pattern_only, "configs": configs, "drift_fit": drift_fit,
    "cosearch_method": cosearch_method, "real_noise": real_noise}


def write(name: str, argv: list[str], args: argparse.Namespace) -> str:
    """The table NAME as Markdown: its header comment, then the table."""
    if name == "portable_numerics":
        only = [c for c in args.cells.split(",") if c] if args.cells else None
        table, sources = portable_numerics(args.log, args.frames, only)
    else:
        if args.runs is None:
            raise ResultsError(f"{name}: expected --runs DIR, the folder holding its sweeps")
        if not args.runs.is_dir():
            raise ResultsError(f"--runs {args.runs}: no such folder; expected the folder holding the sweeps "
                               f"of {name}")
        table, sources = TABLES[name](args.runs)
    return header(argv, sources) + "\n\n" + table + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", choices=(*TABLES, "portable_numerics", "odometry-shifts"),
                        help="the table (odometry-shifts: one cell's shifts as JSON, what portable_numerics runs)")
    parser.add_argument("--runs", type=Path, default=None, help="the folder holding the table's sweep folders")
    parser.add_argument("--out", type=Path, default=None, help="write the Markdown here (default: print it)")
    parser.add_argument("--log", type=Path, default=GOLDEN_LOG, help="portable_numerics: the log (default the golden)")
    parser.add_argument("--frames", type=positive_int, default=None, help="portable_numerics: only the first N frames")
    parser.add_argument("--cells", default=None, help="portable_numerics: only these cells, comma-separated")
    args = parser.parse_args(argv)
    try:
        if args.name == "odometry-shifts":
            print(json.dumps(odometry_shifts(args.log, args.frames)))
            return 0
        text = write(args.name, argv, args)
    except CosearchError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
