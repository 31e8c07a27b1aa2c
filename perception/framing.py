"""Where a marker's centre is when the frame's edge cuts it off.

A blob's centre (its mask's centroid, or its bounding box's middle) is the centre of the
part in view. Once the frame's edge cuts a marker off, that is not the marker's centre: it
lies between the visible edge and the frame's edge, and it stays there however far the
marker runs out of the frame. A centring law on it can hunt for ever: low over a landing
pad that fills the frame from top to bottom, the visible middle is the frame's middle
whatever the drone does.

A square pad (at any yaw) or a disc is as tall as it is wide: the axis that shows it whole
measures its size in this frame, and on an axis that cuts it on one side its centre is
half that size from the visible edge. An axis that cuts it on both sides shows no edge:
its centre is anywhere on that axis where the pad covers the whole frame, unobservable.

:func:`frame_cut` says, for one detection's bounding box, which sides the frame cuts, and
gives the centre from the pad's size on the cut axes. Pure: the frame's size comes from
the caller (the camera profile).
"""

from __future__ import annotations

from dataclasses import dataclass

# The detectors' boxes are whole pixels and the colour mask's open may leave the outermost
# row or column unset: a box within this many pixels of the frame's edge touches it.
EDGE_PX = 1


@dataclass(frozen=True)
class FrameCut:
    """One detection against the frame.

    cut_u, cut_v: which sides the frame cuts on each axis: "" (whole), "low" (u = 0 or
                  v = 0 side), "high" (the width or height side) or "both".
    size_px:      the marker's size in this frame (its extent on an axis that shows it
                  whole, else the caller's size_px), None when neither gives it.
    u, v:         its centre: the detection's own on a whole axis, half the size from the
                  visible edge on an axis cut on one side, None on an axis cut on both
                  sides (or cut on one side with no size known).
    """

    cut_u: str
    cut_v: str
    size_px: float | None
    u: float | None
    v: float | None

    @property
    def fills(self) -> bool:
        """The marker covers the frame from edge to edge on some axis."""
        return "both" in (self.cut_u, self.cut_v)

    @property
    def cut(self) -> bool:
        """The frame cuts the marker off on some side."""
        return bool(self.cut_u or self.cut_v)

    def fits(self, centre: tuple[float, float], width: int, height: int) -> bool:
        """Whether the marker, centred on `centre`, would be wholly in the frame (False when
        its size is unknown)."""
        if self.size_px is None:
            return False
        half = self.size_px / 2
        return half <= min(centre[0], width - centre[0]) and half <= min(centre[1], height - centre[1])


def _cut(lo: int, length: int, extent: int) -> str:
    low = lo <= EDGE_PX
    high = lo + length >= extent - EDGE_PX
    return "both" if low and high else "low" if low else "high" if high else ""


def _axis(cut: str, lo: int, length: int, own: float, size: float | None) -> float | None:
    if not cut:
        return own
    if cut == "both" or size is None:
        return None
    return lo + length - size / 2 if cut == "low" else lo + size / 2


def frame_cut(bbox: tuple[int, int, int, int], centre: tuple[float, float], width: int, height: int,
              size_px: float | None = None) -> FrameCut:
    """The detection with bounding box `bbox` (x, y, w, h) and centre `centre` (u, v) in a
    `width` x `height` frame, for a marker as tall as it is wide (a square pad, a disc).
    size_px: its size when no axis of this frame shows it whole (e.g. the last frame's)."""
    x, y, w, h = bbox
    cut_u, cut_v = _cut(x, w, width), _cut(y, h, height)
    size = float(w) if not cut_u else float(h) if not cut_v else size_px
    return FrameCut(cut_u, cut_v, size, _axis(cut_u, x, w, centre[0], size), _axis(cut_v, y, h, centre[1], size))
