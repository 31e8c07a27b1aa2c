"""The base of the drone mission leaves: the tick's observation and CoBot status from the
blackboard, detections from Vision, and the tick's one velocity command."""

from __future__ import annotations

from typing import Any

from behaviours.base import Leaf
from behaviours.context import COBOT_STATUS_KEY, COMMAND_KEY, OBSERVATION_KEY, MissionContext, Sighting
from control import VelocityCommand
from perception import Detection
from robots.interfaces import CoBotStatus, Observation

FOCAL_PX = 700.0   # bottom camera focal length the image-frame maths assume (DESIGN.md)


class MissionLeaf(Leaf):
    """A Leaf that flies: helpers over the MissionContext and the blackboard.

    What the runner asks of a tree it asks of its leaves, so any leaf can take part:
    `searched_marker()` (the marker this leaf looks for or centres on: a mission that
    searched and never saw it ends `not_found`), `centring_marker()` (the marker it
    centres over: a mission that saw it and never centred failed) and `RIDES_COBOT`
    (the drone travels on the CoBot: a flight that ends on the floor failed)."""

    context: MissionContext
    RIDES_COBOT = False

    def searched_marker(self) -> str | None:
        return None

    def centring_marker(self) -> str | None:
        return None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        if not isinstance(self.context, MissionContext):
            raise RuntimeError(f"{self._label()} needs setup(context=MissionContext, now_ns=...)")

    # What the tick saw ------------------------------------------------------------------
    @property
    def observation(self) -> Observation:
        return self.read_key(OBSERVATION_KEY)

    @property
    def cobot_status(self) -> CoBotStatus:
        return self.read_key(COBOT_STATUS_KEY)

    def now(self) -> int:
        assert self.now_ns is not None
        return self.now_ns()

    def detect(self, marker: str) -> Detection | None:
        """The best detection of `marker` in this tick's frame (None if absent or dropped)."""
        obs = self.observation
        found = self.context.vision.get(marker, obs.frame, obs.stamp_ns)
        if found is not None and marker not in self.context.sightings:
            self.context.sightings[marker] = Sighting(marker, self.now(), found.u, found.v)
            self.log(f"first sighting of {marker!r} at ({found.u:.0f}, {found.v:.0f}) px")
        position = self.context.odometry_position
        if found is not None and position is not None:
            # Where the marker is on the odometry map: here plus its offset in the image
            # (image up = forward, image left = left), in metres at this altitude.
            alt = max(obs.navdata.altitude_m, 0.2)
            self.context.last_seen[marker] = (position[0] + (180.0 - found.v) * alt / FOCAL_PX,
                                              position[1] + (320.0 - found.u) * alt / FOCAL_PX)
        return found

    def fly_toward(self, point: tuple[float, float], controller, limit_px: float = 100.0) -> bool:
        """One tick toward `point` on the odometry map by an imagined marker placed where
        the point would appear in the image (at most `limit_px` out: the paper's speed).
        Returns True when the point is within the controller's threshold."""
        here = self.context.odometry_position
        nav = self.observation.navdata
        alt = max(nav.altitude_m, 0.2)
        fwd, left = point[0] - here[0], point[1] - here[1]
        target = (320.0 - left * FOCAL_PX / alt, 180.0 - fwd * FOCAL_PX / alt)
        distance = ((target[0] - 320.0) ** 2 + (target[1] - 180.0) ** 2) ** 0.5
        if distance > limit_px:
            scale = limit_px / distance
            target = (320.0 + (target[0] - 320.0) * scale, 180.0 + (target[1] - 180.0) * scale)
        if controller.within_threshold(target):
            return True
        self.command(controller.command(target, self.context.frame_period_s, nav.altitude_m,
                                        attitude=nav.attitude[:2] if nav.attitude else None), record=False)
        return False

    # What the tick does -----------------------------------------------------------------
    def command(self, command: VelocityCommand, record: bool = True) -> None:
        """Issue this tick's velocity command. The first command of a tick wins; a second
        one is refused and counted (two leaves flying at once is a tree bug)."""
        if self.read_key(COMMAND_KEY, None) is not None:
            self.context.commands_conflicting += 1
            return
        self.write_key(COMMAND_KEY, (command, self.name))
        if record:
            self.context.trajectory.record(command, self.context.frame_period_s)

    def log(self, text: str, level: str = "info") -> None:
        self.context.log(self.now(), self.name, text, level)
