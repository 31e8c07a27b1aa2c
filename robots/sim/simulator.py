"""The simulation: one world, one seeded random stream, a fixed-step clock, the CoBot and
the drone. `step()` advances one camera frame (physics in finer sub-steps).

Determinism: a `numpy.random.SeedSequence(seed)` is split into one child generator per
noise source, so the same seed gives byte-identical frames and switching one source off
does not shift the draws of another. Faults (robots.sim.faults) draw from one more child,
after the noise sources', so adding a fault never shifts a noise draw."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.portable import baseline_kernels
from robots.interfaces import Pose2D
from robots.profiles import PlatformProfile
from robots.sim.camera import BottomCameraRenderer, CameraPose
from robots.sim.cobot import SimCoBot
from robots.sim.drone import LandingResult, SimDrone
from robots.sim.estimates import Estimates
from robots.sim.fault_schedule import FaultSchedule, schedule_for
from robots.sim.faults import Fault
from robots.sim.floorplan import TexturedPlane, build_deck, build_floor
from robots.sim.world import World

PHYSICS_SUBSTEPS = 4
RNG_STREAMS = ("drift", "drift_process", "link", "camera", "navdata", "video")
# The faults' stream is child number len(RNG_STREAMS): SeedSequence children depend only on
# their index, so spawning one more leaves every noise stream as it was.
FAULT_STREAM = len(RNG_STREAMS)
# The optical-flow estimator's error came after the faults, on the child after theirs.
ESTIMATOR_STREAM = FAULT_STREAM + 1
# The estimate-noise models (robots.sim.estimates) came next, one child each.
ATTITUDE_STREAM = ESTIMATOR_STREAM + 1
LOCALISATION_STREAM = ESTIMATOR_STREAM + 2
AIRFRAME_STREAM = ESTIMATOR_STREAM + 3


@dataclass(frozen=True)
class Scene:
    """The painted planes of a world; built once (it takes a fraction of a second) and
    shared by every simulation of that world."""

    world: World
    floor: TexturedPlane
    deck: TexturedPlane

    @classmethod
    def build(cls, world: World) -> "Scene":
        # Painted on OpenCV's baseline kernels: the same texels on every CPU (perception.portable).
        with baseline_kernels():
            return cls(world, build_floor(world), build_deck(world))


@dataclass(frozen=True)
class GroundTruth:
    """What really happened; logged in simulation, never read by the controller."""

    stamp_ns: int
    drone: CameraPose
    drone_velocity: tuple[float, float, float]
    cobot: Pose2D


class SimClock:
    """Mission clock in integer nanoseconds: tick n is at n * 1e9 // rate, so it never drifts."""

    def __init__(self, frame_rate: float) -> None:
        self.frame_rate = frame_rate
        self.tick = 0
        self.now_ns = 0

    def time_of(self, tick: int) -> int:
        return int(tick * 1_000_000_000 // self.frame_rate)


class Simulation:
    def __init__(self, scene: Scene | World, profile: PlatformProfile, seed: int = 0,
                 noise: str = "nominal", faults: Sequence[Fault] = (), frames_ahead: bool = False) -> None:
        """faults: in addition to the world's own `faults:` (robots.sim.faults). frames_ahead:
        make each camera frame on a thread while the tick before it runs (the same frames;
        robots.sim.frame_ahead), for a caller that reads the drone once every step."""
        if isinstance(scene, World):
            scene = Scene.build(scene)
        self.scene = scene
        self.world = scene.world
        self.profile = profile
        self.seed = seed
        self.noise = noise
        level = profile.noise_level(noise)
        children = np.random.SeedSequence(seed).spawn(AIRFRAME_STREAM + 1)
        rngs = [np.random.default_rng(child) for child in children[:FAULT_STREAM]]
        rngs.append(np.random.default_rng(children[ESTIMATOR_STREAM]))
        self.faults: FaultSchedule = schedule_for(self.world, faults, children[FAULT_STREAM])
        self.estimates = Estimates.build(level.estimation, profile.estimate_model_for(level), profile.dynamics,
                                         (np.random.default_rng(children[ATTITUDE_STREAM]),
                                          np.random.default_rng(children[LOCALISATION_STREAM]),
                                          np.random.default_rng(children[AIRFRAME_STREAM])))
        self.clock = SimClock(profile.camera.frame_rate)
        self.cobot = SimCoBot(self.world, self.faults, lambda: self.clock.now_ns,
                              localisation=self.estimates.localisation)
        # The renderer draws the sensor's image; the drone's camera noise scales it to the stream.
        renderer = BottomCameraRenderer(profile.camera.sensor, scene.floor, scene.deck,
                                        self.world.cobot.deck_height_m)
        self.renderer = renderer
        self.drone = SimDrone(profile, level, renderer, self.cobot, lambda: self.clock.now_ns, rngs,
                              faults=self.faults, estimates=self.estimates)
        if frames_ahead:
            self.drone.make_frames_ahead(lambda: self.clock.time_of(self.clock.tick + 1))

    @property
    def now_ns(self) -> int:
        return self.clock.now_ns

    def step(self) -> None:
        """Advance one frame period."""
        start = self.clock.now_ns
        end = self.clock.time_of(self.clock.tick + 1)
        for i in range(1, PHYSICS_SUBSTEPS + 1):
            t = start + (end - start) * i // PHYSICS_SUBSTEPS
            dt = (t - self.clock.now_ns) * 1e-9
            self.clock.now_ns = t
            self.cobot.step(dt)
            self.drone.step(dt)
        self.clock.tick += 1

    def close(self) -> None:
        """End the camera thread of frames_ahead (a no-op without it)."""
        self.drone.close()

    def run_for(self, seconds: float) -> None:
        for _ in range(int(round(seconds * self.clock.frame_rate))):
            self.step()

    def truth(self) -> GroundTruth:
        s = self.drone.s
        gx, gy = s.ground_velocity
        return GroundTruth(self.clock.now_ns, self.drone.camera_pose(), (gx, gy, s.vz), self.cobot.pose)

    @property
    def landing(self) -> LandingResult | None:
        return self.drone.landing
