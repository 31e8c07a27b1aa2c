"""Pictures for people: the top-down plan of a world, and a flown mission drawn on it
(the drone's true path coloured by phase, the CoBot's route, where the target was seen
and where the drone landed: the paper's Figure 7 from real data)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from behaviours.base import PortError, is_reference  # noqa: E402
from robots.sim.floorplan import TexturedPlane  # noqa: E402
from robots.sim.world import MARKER_PAINT, World  # noqa: E402

PREVIEW_TEXELS = 1600   # longest side of the floor image drawn under the plan


def _rgb(bgr: Sequence[int]) -> tuple[float, float, float]:
    return (bgr[2] / 255, bgr[1] / 255, bgr[0] / 255)


def plan_figure(world: World, floor: TexturedPlane, title: str | None = None):
    """A matplotlib figure of the world seen from above: floor, corridors, places, markers,
    the CoBot's start. Returns (figure, axes) so callers can draw paths on top."""
    w, h = world.floor.size
    scale = min(1.0, PREVIEW_TEXELS / max(floor.image.shape[:2]))
    preview = cv2.resize(floor.image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    aspect = h / w
    fig, ax = plt.subplots(figsize=(10, max(3.5, 10 * aspect + 0.8)), dpi=110)
    ax.imshow(cv2.cvtColor(preview, cv2.COLOR_BGR2RGB), extent=(0, w, 0, h), origin="upper",
              alpha=0.85, interpolation="bilinear")
    for a, b in world.corridors:
        pa, pb = world.places[a], world.places[b]
        ax.plot([pa.x, pb.x], [pa.y, pb.y], color="#1f3b73", lw=3, alpha=0.55, solid_capstyle="round",
                zorder=2)
    for place in world.places.values():
        ax.plot(place.x, place.y, "o", color="#1f3b73", ms=7, zorder=3)
        ax.annotate(place.name, (place.x, place.y), xytext=(6, 6), textcoords="offset points",
                    fontsize=9, color="#0d1b3a",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8), zorder=6)
        if place.heading is not None:
            ax.annotate("", xy=(place.x + 0.35 * math.cos(place.heading), place.y + 0.35 * math.sin(place.heading)),
                        xytext=(place.x, place.y), arrowprops=dict(arrowstyle="->", color="#1f3b73", lw=1.5),
                        zorder=3)
    for area in world.areas:
        ax.add_patch(Polygon(area.polygon, fill=False, ec="#5f3dc4", lw=1.4, ls=":", zorder=3))
        for part in area.keep_outs:
            ax.add_patch(Polygon(part, fill=True, fc="#495057", ec="#212529", alpha=0.45, hatch="//", zorder=3))
        ax.annotate(f"area {area.name}", (area.min_xy[0], area.max_xy[1]), xytext=(3, -11),
                    textcoords="offset points", fontsize=8, color="#5f3dc4", zorder=6)
    for m in world.markers:
        colour = _rgb(MARKER_PAINT[m.colour]) if m.kind == "colour" else (0.1, 0.1, 0.1)
        ax.add_patch(Circle((m.x, m.y), max(m.size_m, 0.12), fill=False, ec="black", lw=1.2, zorder=4))
        label = m.name + (f" ({m.colour})" if m.kind == "colour" else f" ({m.kind} {m.tag_id})")
        ax.annotate(label, (m.x, m.y), xytext=(8, -14), textcoords="offset points", fontsize=9,
                    color="black", bbox=dict(boxstyle="round,pad=0.2", fc=colour + (0.25,), ec="none"),
                    zorder=6)
    start = world.places[world.cobot.start]
    theta = start.heading or 0.0
    r = world.cobot.deck_diameter_m / 2
    ax.add_patch(Circle((start.x, start.y), r, fc=_rgb((60, 60, 60)), ec="black", alpha=0.9, zorder=4))
    pad = world.cobot.pad.size_m / 2
    c, s = math.cos(theta), math.sin(theta)
    ax.add_patch(Polygon([(start.x + c * a - s * b, start.y + s * a + c * b)
                          for a, b in ((pad, pad), (-pad, pad), (-pad, -pad), (pad, -pad))],
                         fc=_rgb(MARKER_PAINT[world.cobot.pad.colour]), ec="none", zorder=5))
    ax.annotate("CoBot start", (start.x, start.y), xytext=(8, -22), textcoords="offset points",
                fontsize=9, bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8),
                zorder=6)
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(title or f"world '{world.name}'")
    ax.grid(True, color="white", alpha=0.35, lw=0.6)
    return fig, ax


def save_plan(world: World, floor: TexturedPlane, out: str | Path, *, title: str | None = None,
              path_xy: Sequence[tuple[float, float]] | None = None,
              zoom: tuple[float, float, float, float] | None = None,
              landing: tuple[float, float] | None = None) -> Path:
    """Write the plan (and a flown path, if given) as a PNG."""
    fig, ax = plan_figure(world, floor, title)
    if path_xy:
        xs, ys = zip(*path_xy)
        ax.plot(xs, ys, color="#e8590c", lw=2.2, zorder=7, label="drone path (ground truth)")
        ax.plot(xs[0], ys[0], "^", color="#e8590c", ms=9, zorder=8, label="start")
        ax.legend(loc="upper right", fontsize=9, framealpha=0.9)
    if landing is not None:
        ax.plot(*landing, "x", color="#c92a2a", ms=11, mew=2.5, zorder=9, label="landing")
        ax.legend(loc="upper right", fontsize=9, framealpha=0.9)
    if zoom is not None:
        ax.set_xlim(zoom[0], zoom[1])
        ax.set_ylim(zoom[2], zoom[3])
    return save_figure(fig, out)


def save_figure(fig, out: str | Path) -> Path:
    """Write a plan figure as a PNG (its folder made) and close it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


# A flown mission on the plan ---------------------------------------------------------------
PHASE_COLOURS = ("#e8590c", "#2b8a3e", "#1971c2", "#ae3ec9", "#f08c00", "#0c8599", "#c2255c",
                 "#5c940d", "#364fc7", "#862e9c")


def phase_of(tick) -> str:
    """The phase of a tick: the running leaf's type, with the marker it works on
    (`CentreOnMarker target` and `CentreOnMarker home` are different phases); in a
    statechart, its first active atomic state in document order (`state centre`)."""
    tip = tick.root.tip()
    if tip is None:
        return "-"
    chart = (getattr(tick.context, "charts", None) or {}).get(tip.name) if type(tip).__name__ == "StateChart" else None
    if chart is not None:           # a statechart: coloured by its first active atomic state
        return f"state {chart['atomic'][0]}" if chart.get("atomic") else "StateChart"
    ports = [p.name for p in getattr(tip, "PORTS", ())]
    marker = tip.raw_port("marker") if "marker" in ports else None
    if is_reference(marker):        # `{pad}` names a key; the legend shows the marker it holds
        try:
            marker = tip.port("marker")
        except PortError:
            pass
    kind = type(tip).__name__
    return f"{kind} {marker}" if isinstance(marker, str) and marker else kind


@dataclass
class FlightTrace:
    """A runner observer collecting the ground truth a trajectory plot needs (simulator
    only: ticks without truth are skipped)."""

    drone_xy: list[tuple[float, float]] = field(default_factory=list)
    phases: list[str] = field(default_factory=list)
    cobot_xy: list[tuple[float, float]] = field(default_factory=list)
    airborne: list[bool] = field(default_factory=list)

    def __call__(self, tick) -> None:
        if tick.truth is None:
            return
        self.drone_xy.append((tick.truth.drone.x, tick.truth.drone.y))
        self.cobot_xy.append((tick.truth.cobot.x, tick.truth.cobot.y))
        self.phases.append(phase_of(tick))
        self.airborne.append(tick.observation.navdata.state.value != "landed")


def _runs(trace: FlightTrace):
    """Consecutive airborne ticks of one phase, as (phase, [points]); each run starts at the
    previous run's last point so the coloured path has no gaps."""
    runs: list[tuple[str, list[tuple[float, float]]]] = []
    previous: tuple[float, float] | None = None
    for xy, phase, flying in zip(trace.drone_xy, trace.phases, trace.airborne):
        if not flying:
            previous = None
            continue
        if runs and runs[-1][0] == phase and previous is not None:
            runs[-1][1].append(xy)
        else:
            runs.append((phase, [previous, xy] if previous is not None else [xy]))
        previous = xy
    return runs


def save_trajectory(world: World, floor: TexturedPlane, trace: FlightTrace, out: str | Path, *,
                    title: str | None = None, sighting: tuple[float, float] | None = None,
                    landing: tuple[float, float] | None = None, zoom_to_flight: bool = False,
                    located: tuple[float, float] | None = None,
                    located_truth: tuple[float, float] | None = None) -> Path:
    """Write the plan with the mission on it as a PNG: CoBot route (dashed), drone path
    coloured by phase, the target sighting (star), the landing point (x) and, for a
    mission that put the target on the map, its estimated and true positions."""
    fig, ax = plan_figure(world, floor, title)
    if trace.cobot_xy and math.dist(trace.cobot_xy[0], trace.cobot_xy[-1]) + \
            max(math.dist(trace.cobot_xy[0], p) for p in trace.cobot_xy) > 0.05:
        xs, ys = zip(*trace.cobot_xy)
        ax.plot(xs, ys, ls="--", color="#343a40", lw=2.0, zorder=6, label="CoBot route")
        ax.add_patch(Circle(trace.cobot_xy[-1], world.cobot.deck_diameter_m / 2, fill=False, ec="#343a40",
                            lw=1.5, ls="--", zorder=6))
        ax.annotate("CoBot end", trace.cobot_xy[-1], xytext=(14, -4), textcoords="offset points", fontsize=8,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8), zorder=6)
    colours: dict[str, str] = {}
    for phase, points in _runs(trace):
        first = phase not in colours       # one legend entry per phase, in flight order
        colour = colours.setdefault(phase, PHASE_COLOURS[len(colours) % len(PHASE_COLOURS)])
        xs, ys = zip(*points)
        ax.plot(xs, ys, color=colour, lw=2.4, zorder=7, solid_capstyle="round", label=phase if first else None)
    if sighting is not None:
        ax.plot(*sighting, "*", color="#ffd43b", mec="black", ms=17, zorder=9, label="drone at first sight of the target")
    if landing is not None:
        ax.plot(*landing, "x", color="#c92a2a", ms=11, mew=2.5, zorder=9, label="landing")
    if located_truth is not None:
        ax.plot(*located_truth, "o", color="none", mec="black", mew=1.8, ms=13, zorder=9,
                label="target (true position)")
    if located is not None:
        ax.plot(*located, "P", color="#f03e3e", mec="white", ms=11, zorder=10, label="target (estimated on the map)")
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9,
                  title="drone phase (running leaf)", title_fontsize=8)
    if zoom_to_flight and trace.drone_xy:
        xs, ys = zip(*(trace.drone_xy + trace.cobot_xy))
        pad = 0.6
        ax.set_xlim(max(0, min(xs) - pad), min(world.floor.size[0], max(xs) + pad))
        ax.set_ylim(max(0, min(ys) - pad), min(world.floor.size[1], max(ys) + pad))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out
