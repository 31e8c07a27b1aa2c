"""The controller presets by name: "paper" (PaperController, the paper's equations 1-4)
and "improved" (PidController, the PID), each with its gains."""

from __future__ import annotations

import dataclasses

from control.image_controller import ControllerGains, PidController
from control.paper_controller import PaperController

__all__ = ["PRESETS", "make_controller"]

PRESETS = ("improved", "paper")


def make_controller(name: str, *, focal_px: float, centre: tuple[float, float], **overrides):
    """A fresh controller for a preset name: "paper" (PaperController, eq. 1-4) or
    "improved" (PidController, the PID), for a camera of focal length focal_px (px) whose
    drone sits at pixel `centre`; `overrides` replace fields of its gains (a leaf's
    threshold_px)."""
    key = name.strip().lower() if isinstance(name, str) else name
    if key == "paper":
        return PaperController(dataclasses.replace(ControllerGains.paper(focal_px=focal_px, centre=centre), **overrides))
    if key == "improved":
        return PidController(dataclasses.replace(ControllerGains.improved(focal_px=focal_px, centre=centre), **overrides))
    raise ValueError(f"Unknown controller {name!r}; expected one of: {', '.join(PRESETS)}.")
