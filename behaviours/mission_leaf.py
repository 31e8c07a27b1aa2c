"""The base of the drone mission leaves: the tick's observation and CoBot status from the
blackboard, detections from Vision, and the tick's one velocity command."""

from __future__ import annotations

from typing import Any

from behaviours.base import Leaf
from behaviours.context import COBOT_STATUS_KEY, COMMAND_KEY, OBSERVATION_KEY, MissionContext, Sighting
from control import VelocityCommand
from perception import Detection
from robots.interfaces import CoBotStatus, Observation


class MissionLeaf(Leaf):
    """A Leaf that flies: helpers over the MissionContext and the blackboard."""

    context: MissionContext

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
            # Where the marker is on the odometry map: here plus its offset in the image.
            fwd, left = self.context.metres_from_pixel(found.u, found.v, obs.navdata.altitude_m)
            self.context.last_seen[marker] = (position[0] + fwd, position[1] + left)
        return found

    def fly_toward(self, point: tuple[float, float], controller, limit_px: float = 100.0) -> bool:
        """One tick toward `point` on the odometry map by an imagined marker placed where
        the point would appear in the image, at most `limit_px` out. Farther than that it
        is flown as an imagined target (a constant command: the improved controller's
        feed-forward, the paper's P law at that offset); within it the controller closes
        the loop on the point itself, so a PID's derivative brakes the approach.
        Returns True when the point is within the controller's threshold."""
        here = self.context.odometry_position
        nav = self.observation.navdata
        target = self.context.pixel_from_metres(point[0] - here[0], point[1] - here[1], nav.altitude_m)
        cu, cv = controller.gains.centre
        distance = ((target[0] - cu) ** 2 + (target[1] - cv) ** 2) ** 0.5
        far = distance > limit_px
        if far:
            scale = limit_px / distance
            target = (cu + (target[0] - cu) * scale, cv + (target[1] - cv) * scale)
        if controller.within_threshold(target):
            return True
        self.command(controller.command(target, self.context.frame_period_s, nav.altitude_m, imagined=far,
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
