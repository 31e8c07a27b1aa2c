"""The simulator backend: world files, procedural floors, the bottom-camera renderer,
ARDrone-fitted dynamics with drift, the CoBot, and named seeded faults."""

from robots.sim.camera import BottomCameraRenderer, CameraPose, project
from robots.sim.cobot import SimCoBot, shortest_path
from robots.sim.drone import LandingResult, SimDrone
from robots.sim.fault_schedule import FaultSchedule
from robots.sim.faults import FAULT_KINDS, Fault, FaultError, parse_fault
from robots.sim.simulator import GroundTruth, Scene, SimClock, Simulation
from robots.sim.world import World
from robots.sim.world_file import load_world, parse_world

__all__ = ["BottomCameraRenderer", "CameraPose", "FAULT_KINDS", "Fault", "FaultError", "FaultSchedule",
           "GroundTruth", "LandingResult", "Scene",
           "SimClock", "SimCoBot", "SimDrone", "Simulation", "World", "load_world", "parse_world",
           "project", "shortest_path"]
