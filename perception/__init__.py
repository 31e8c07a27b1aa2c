"""Perception for cosearch: bottom-camera frame -> detections and visual odometry.
Pure functions and small classes over numpy arrays; no I/O, no other cosearch package."""

from perception.colour import BUILTIN_COLOURS, ColourDetector, ColourSpec, colour_spec, to_hsv
from perception.detection import Detection
from perception.fiducial import DEFAULT_DICTIONARY, FiducialDetector, dictionary_names
from perception.odometry import OdometryStep, VisualOdometry, integrate_steps
from perception.vision import Vision

__all__ = [
    "BUILTIN_COLOURS",
    "DEFAULT_DICTIONARY",
    "ColourDetector",
    "ColourSpec",
    "Detection",
    "FiducialDetector",
    "OdometryStep",
    "Vision",
    "VisualOdometry",
    "colour_spec",
    "dictionary_names",
    "integrate_steps",
    "to_hsv",
]
