"""What moves: the Drone and CoBot interfaces, platform profiles, and their backends
(robots/sim for the simulator; hardware adapters later). Behaviours touch robots only
through the interfaces defined here."""

from robots.interfaces import (
    CoBot,
    CoBotState,
    CoBotStatus,
    Drone,
    FlightState,
    NavData,
    Observation,
    Pose2D,
)
from robots.profiles import CameraIntrinsics, PlatformProfile, load_profile, profile_names

__all__ = [
    "CameraIntrinsics",
    "CoBot",
    "CoBotState",
    "CoBotStatus",
    "Drone",
    "FlightState",
    "NavData",
    "Observation",
    "PlatformProfile",
    "Pose2D",
    "load_profile",
    "profile_names",
]
