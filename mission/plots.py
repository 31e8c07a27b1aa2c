"""Pictures for people: the top-down plan of a world, with an optional flown path."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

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
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
