"""Drawing detections over a frame, for people: circles, boxes, tag outlines and labels."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

from perception.detection import Detection

LABEL_BGR = (255, 255, 255)
OUTLINE_BGR = (0, 255, 255)


def draw_detections(frame: np.ndarray, detections: Iterable[Detection]) -> np.ndarray:
    """A copy of `frame` with each detection's outline, centre and `name (u, v)` label."""
    out = frame.copy()
    for d in detections:
        centre = (int(round(d.u)), int(round(d.v)))
        if d.corners is not None:
            pts = np.array(d.corners, np.float32).round().astype(np.int32)
            cv2.polylines(out, [pts], True, OUTLINE_BGR, 2, cv2.LINE_AA)
        else:
            x, y, w, h = d.bbox
            radius = max(4, int(round(0.5 * max(w, h))))
            cv2.circle(out, centre, radius, OUTLINE_BGR, 2, cv2.LINE_AA)
        cv2.drawMarker(out, centre, OUTLINE_BGR, cv2.MARKER_CROSS, 14, 2, cv2.LINE_AA)
        label = f"{d.marker} ({d.u:.0f}, {d.v:.0f})" + (f" id {d.tag_id}" if d.tag_id is not None else "")
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
        x0 = min(max(centre[0] + 12, 2), out.shape[1] - tw - 6)
        y0 = min(max(centre[1] - 12, th + 6), out.shape[0] - base - 4)
        cv2.rectangle(out, (x0 - 3, y0 - th - 4), (x0 + tw + 3, y0 + base + 1), (0, 0, 0), -1)
        cv2.putText(out, label, (x0, y0), cv2.FONT_HERSHEY_SIMPLEX, 0.5, LABEL_BGR, 1, cv2.LINE_AA)
    return out
