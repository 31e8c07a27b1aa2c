"""What a sweep reports, per task: the metrics that mean something for it (with names and
units), the printed summary, summary.png and the paper's table.

A task's metrics: the paper's three experiments report the paper's time (section 6) and,
for the one that lands back home, the distance from the launch pad; the others (cobot or
a tree file) the mission time and the landing error on the pad. A forward search lands
where it hovers, so its distance from the launch pad is not reported as an error."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mission import object_sweep

# Section 6 of the paper: 20 trials each, marker 2.0 m ahead.
PAPER_RESULTS: dict[str, dict] = {
    "centre": {"mean_s": 0.7, "sd_s": 0.47, "success": "20/20",
               "sentence": "14 out of 20 times, drone takes 1 ms and 6 out of 20 times, it takes 0 ms to reach "
                           "the center of marker [...] mean is around 0.7 and standard deviation is 0.4702 (6.1)"},
    "forward": {"mean_s": 9.40, "sd_s": 0.82, "success": "20/20",
                "sentence": "Drone performs forward search and hovers above the marker once it reaches within a "
                            "threshold of 50 units of pixel distance [...] standard deviation of 0.8208 with a "
                            "mean of 9.40 (6.2)"},
    "forward-return": {"mean_s": 16.25, "sd_s": 3.55, "success": "20/20",
                       "sentence": "a standard deviation of 3.5522 and mean of 16.2500 [...] For 17 times, time "
                                   "reported is similar with a standard deviation of 1.1663, but there are two "
                                   "cases where the time taken is 25 ms and one case where it is 22 ms (6.3)"},
}
STRIP_PLOT_MAX_N = 15      # up to this many values a panel shows every trial, not a histogram


@dataclass(frozen=True)
class Metric:
    """One reported quantity: its trials.csv column, what it measures, its unit and the
    factor from the column's SI value to that unit."""

    key: str
    name: str
    unit: str
    scale: float = 1.0


MISSION_TIME = Metric("mission_time_s", "mission time", "s")
PAD_ERROR = Metric("landing_error_m", "landing error (from the pad centre)", "cm", 100.0)
# Printed for every task after its own metrics (trials.csv's target_seen_s); not a panel of summary.png.
FIRST_SIGHTING = Metric("target_seen_s", "time to first sighting", "s")
TASK_METRICS: dict[str, tuple[Metric, ...]] = {
    "centre": (Metric("paper_time_s", "centring time", "s"), MISSION_TIME),
    "forward": (Metric("paper_time_s", "search and hover time", "s"), MISSION_TIME),
    "forward-return": (Metric("paper_time_s", "search, return and land time", "s"),
                       Metric("landing_error_m", "distance from the launch pad at landing", "cm", 100.0)),
}


def task_metrics(task: str) -> tuple[Metric, ...]:
    """The metrics of a task (`paper-forward` reports what `forward` does; a tree file or
    `cobot`: mission time and landing error)."""
    return TASK_METRICS.get(task.removeprefix("paper-"), (MISSION_TIME, PAD_ERROR))


def _num(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def summary_lines(summary: dict) -> list[str]:
    """The printed summary of one sweep: success rate, the task's metrics and the time to
    the first sighting of the target (every task has one), each as mean, sd, median, p95."""
    rate = summary["success_rate"]
    out = [f"  success rate       {summary['successes']}/{summary['trials_done']}"
           + (f" ({rate:.0%})" if rate is not None else "")
           + ("" if summary["statuses"].keys() <= {"succeeded"} else
              "  [" + ", ".join(f"{k} {v}" for k, v in summary["statuses"].items()) + "]")]
    paper = PAPER_RESULTS.get(summary["task"].removeprefix("paper-"))
    for metric in (*task_metrics(summary["task"]), FIRST_SIGHTING):
        if metric.key not in summary:     # a summary.json written before the metric was summarised
            continue
        s, k, u = summary[metric.key], metric.scale, metric.unit
        line = (f"  {metric.name}: -" if not s["n"] else
                f"  {metric.name}: mean {s['mean'] * k:.2f} {u}, sd {s['sd'] * k:.2f}, median {s['median'] * k:.2f}, "
                f"p95 {s['p95'] * k:.2f} (n={s['n']})")
        if paper is not None and metric.key == "paper_time_s":
            line += f"; paper {paper['mean_s']:.2f} s" + (f", sd {paper['sd_s']:.2f}" if paper["sd_s"] else "")
        out.append(line)
    if "object_search" in summary:
        out += object_sweep.summary_lines(summary["object_search"], summary["trials_done"])
    return out


ROW_NAMES = {"paper": "paper's method in cosearch", "improved": "cosearch's method"}


def paper_table(results: list) -> str:
    """Markdown: per experiment the paper's published row, then each flown row."""
    lines = ["| experiment | row | success | clock mean (s) | clock sd (s) | exact mean (s) | exact sd (s) "
             "| exact p95 (s) | mission time mean (s) | landing error p95 (cm) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for experiment in PAPER_RESULTS:
        p = PAPER_RESULTS[experiment]
        lines.append(f"| {experiment} | the paper | {p['success']} | {_num(p['mean_s'])} | {_num(p['sd_s'])} "
                     f"| - | - | - | - | - |")
        for r in results:
            if r.spec.task.removeprefix("paper-") != experiment:
                continue
            s = r.summary
            c, t, m, e = s["paper_clock_s"], s["paper_time_s"], s["mission_time_s"], s["landing_error_m"]
            landing = _num(e["p95"] * 100 if e["p95"] is not None else None, 1) if experiment == "forward-return" else "-"
            lines.append(f"| {experiment} | {ROW_NAMES.get(r.spec.controller, r.spec.controller)} "
                         f"| {s['successes']}/{s['trials_done']} | {_num(c['mean'])} | {_num(c['sd'])} "
                         f"| {_num(t['mean'])} | {_num(t['sd'])} | {_num(t['p95'])} | {_num(m['mean'])} | {landing} |")
    return "\n".join(lines)


def metric_notes() -> str:
    """The clocks beside the paper's sentences, for the table's readers."""
    lines = ["What each clock measures (mission/paper_clock.py, paper_interval), beside what the paper says:", ""]
    clocks = {"centre": "first tick of centring (marker in view after take-off) -> within 50 px",
              "forward": "start of the forward leg (the tick after take-off) -> within 50 px of the target",
              "forward-return": "start of the forward leg -> the Land command over home"}
    for experiment in PAPER_RESULTS:
        lines.append(f"- **{experiment}**: {clocks[experiment]}. The paper: \"{PAPER_RESULTS[experiment]['sentence']}\"")
    lines.append("- *clock*: whole seconds, as the paper's log stamped them (its \"ms\" are seconds: 0.7 ms to "
                 "centre and 25 ms to fly 4 m cannot be milliseconds); *exact*: the same interval unrounded.")
    return "\n".join(lines)


def _landed_on_cobot(rows: list[dict]) -> int:
    return sum(1 for row in rows if row.get("landed_on_cobot") in (True, "True"))


def fault_conditions(results: list) -> list[dict]:
    """summary.json of a fault sweep: per condition, its success, outcomes, the trials that
    ended on the CoBot, the generic metrics and, for the object search, its own summary
    (found, charges, flights on the CoBot, map error)."""
    keys = ("success_rate", "successes", "trials_done", "statuses", "mission_time_s", "landing_error_m")
    conditions = []
    for r in results:
        condition = {"faults": list(r.spec.faults), **{k: r.summary[k] for k in keys}}
        condition["landed_on_cobot"] = _landed_on_cobot(r.rows)
        if "object_search" in r.summary:
            condition["object_search"] = r.summary["object_search"]
        conditions.append(condition)
    return conditions


def fault_table(results: list) -> str:
    """Markdown: one row per fault condition with its success rate, what happened, where the
    drone ended (trials, or for the object search flights, that ended on the CoBot) and the
    medians of the task's metrics; the object search adds the area found, the charges and
    the map error."""
    task = results[0].spec.task if results else None
    metrics = task_metrics(task) if results else ()
    searching = task == object_sweep.TASK
    extra = ("found in the right area", "charges", "map error p95 (cm)") if searching else ()
    head = ("fault", "success", "outcomes", "landed on the CoBot", *extra,
            *(f"{m.name} median ({m.unit})" for m in metrics))
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        s = r.summary
        rate = s["success_rate"]
        cells = [" + ".join(r.spec.faults) or "none",
                 f"{s['successes']}/{s['trials_done']}" + (f" ({rate:.0%})" if rate is not None else ""),
                 ", ".join(f"{k} {v}" for k, v in s["statuses"].items())]
        if searching:
            o = s["object_search"]
            error = o["map_error_m"]["p95"]
            cells += [f"{o['flights_landed_on_cobot']} flights", f"{o['found_in_right_area']}/{s['trials_done']}",
                      str(o["charges"]), _num(error * 100 if error is not None else None, 1)]
        else:
            cells.append(f"{_landed_on_cobot(r.rows)}/{s['trials_done']}")
        cells += [_num(s[m.key]["median"] * m.scale if s[m.key]["median"] is not None else None, 1)
                  for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


TITLE_POINTS = 12
# DejaVu Sans averages about 0.6 em a character over lower case, digits and punctuation;
# a little more keeps a line of wide letters inside the figure too.
_EM_PER_CHAR = 0.62


def plot_title(summary: dict, width_in: float) -> str:
    """summary.png's title, wrapped to a figure `width_in` inches wide: the task (for a tree
    or chart file its file name only: the full path is in summary.json, and a deep one would
    not fit), controller, world, successes and the sweep seed."""
    task = summary["task"]
    name = Path(task).name if task.endswith((".xml", ".scxml")) else task
    rate = summary["success_rate"]
    failed = summary["trials_done"] - summary["successes"]
    title = (f"{name} ({summary['controller']} controller, {summary['world']}): "
             f"{summary['successes']}/{summary['trials_done']} succeeded"
             + (f" ({rate:.0%})" if rate is not None else "") + f", sweep seed {summary['sweep_seed']}"
             + (f"; {failed} failed trial{'s' if failed != 1 else ''} not plotted" if failed else ""))
    chars = max(20, int(width_in * 72 / (TITLE_POINTS * _EM_PER_CHAR)))
    # break_long_words: a file name without spaces longer than a line is cut rather than overflowing.
    return textwrap.fill(title, width=chars, break_long_words=True, break_on_hyphens=False)


def save_plot(summary: dict, rows: list[dict], path):
    """summary.png: one panel per metric of the task over the successful trials, in its
    unit; every trial as a point with a box when there are few (<= STRIP_PLOT_MAX_N), a
    histogram otherwise; the paper's figure (mean, and +-1 sd) as a reference line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["success"]]
    metrics = task_metrics(summary["task"])
    paper = PAPER_RESULTS.get(summary["task"].removeprefix("paper-"))
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4))
    for ax, metric in zip(np.atleast_1d(axes), metrics):
        values = np.array([r[metric.key] * metric.scale for r in ok if r[metric.key] is not None], dtype=float)
        label = f"{metric.name} ({metric.unit})"
        if values.size == 0:
            ax.text(0.5, 0.5, "no successful trials" if not ok else "not measured", ha="center", va="center",
                    transform=ax.transAxes)
        elif values.size <= STRIP_PLOT_MAX_N:
            # Seeded jitter: the same sweep draws the same picture.
            jitter = np.random.default_rng(summary["sweep_seed"]).uniform(-0.12, 0.12, values.size)
            ax.boxplot(values, orientation="horizontal", positions=[0], widths=0.5, showfliers=False,
                       medianprops={"color": "tab:orange"})
            ax.plot(values, jitter, "o", color="tab:blue", alpha=0.8, label=f"one trial (n={values.size})")
            ax.set_yticks([])
        else:
            ax.hist(values, bins=min(20, max(5, values.size // 2)), color="tab:blue", edgecolor="white")
            ax.set_ylabel("trials")
        if values.size:
            median = float(np.median(values))
            ax.axvline(median, color="tab:orange", label=f"median {median:.2f} {metric.unit}")
            if values.size > STRIP_PLOT_MAX_N:
                p95 = float(np.percentile(values, 95))
                ax.axvline(p95, color="tab:red", linestyle="--", label=f"p95 {p95:.2f} {metric.unit}")
        if paper is not None and metric.key == "paper_time_s":
            mean, sd = paper["mean_s"], paper["sd_s"]
            ax.axvline(mean, color="black", linestyle=":", lw=2,
                       label=f"paper {mean:.2f} s" + (f" (sd {sd:.2f})" if sd else ""))
            if sd:
                ax.axvspan(mean - sd, mean + sd, color="grey", alpha=0.15, label="paper mean +- 1 sd")
        ax.set_xlabel(label)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(plot_title(summary, fig.get_figwidth()), fontsize=TITLE_POINTS)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
