"""Pure control maths for cosearch: the paper's P controller (eq. 1-4), the improved PID,
descent gain scaling, imagined targets, search-pattern legs and trajectory recording. No I/O,
no other cosearch package."""

from control.attitude import AttitudeHistory
from control.command import VelocityCommand
from control.descent import DescentGains, DescentScaling
from control.heading import heading_change, rotate, rotate_command
from control.image_controller import ControllerGains, ControlTerms, PidController
from control.paper_controller import PaperController
from control.presets import make_controller
from control.imagined import Direction, direction_of, imagined_target, unit_vector
from control.pattern_executor import ExecutorState, PatternExecutor
from control.patterns import (
    Leg,
    ParamSpec,
    PatternRegistry,
    PatternSpec,
    coverage_area,
    default_patterns,
    expanding_square_legs,
    forward_legs,
    lawnmower_legs,
    polyline,
    square_legs,
    total_duration,
    total_length,
    waypoint_legs,
)
from control.speed import SpeedModel
from control.trajectory import Segment, SegmentPlayer, Trajectory, leg_segment

__all__ = [
    "AttitudeHistory",
    "VelocityCommand",
    "heading_change",
    "rotate",
    "rotate_command",
    "ControllerGains",
    "ControlTerms",
    "PidController",
    "PaperController",
    "DescentGains",
    "DescentScaling",
    "make_controller",
    "Direction",
    "direction_of",
    "imagined_target",
    "unit_vector",
    "ExecutorState",
    "Leg",
    "ParamSpec",
    "PatternExecutor",
    "PatternRegistry",
    "PatternSpec",
    "coverage_area",
    "default_patterns",
    "expanding_square_legs",
    "forward_legs",
    "lawnmower_legs",
    "polyline",
    "square_legs",
    "total_duration",
    "total_length",
    "waypoint_legs",
    "SpeedModel",
    "Segment",
    "SegmentPlayer",
    "Trajectory",
    "leg_segment",
]
