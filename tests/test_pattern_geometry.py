"""Patterns fly the geometry they name: measured from the simulator's ground truth, every
corner of every registered pattern (and of hand-written FlyLeg sequences) is where the
pattern puts it, with the default config (legs closed on visual odometry) on a carpet floor."""

from __future__ import annotations

import numpy as np
import pytest

from control import default_patterns, polyline, Leg
from mission.missions import sim_mission
from tests.simworld import make_world
from tests.platform_constants import SPEED

WORLD = make_world(floor={"size": [9.0, 8.0], "texture": "carpet", "seed": 3, "resolution": 0.003},
                   places={"a": {"position": [3.0, 3.0], "heading_deg": 0}}, corridors=[])
PATTERNS = {
    "forward": ({"distance": 1.5}, '<FollowPattern pattern="forward" distance="1.5"/>'),
    "square": ({"side": 2.0}, '<FollowPattern pattern="square" side="2.0"/>'),
    "lawnmower": ({"width": 2.0, "length": 1.5, "spacing": 1.0},
                  '<FollowPattern pattern="lawnmower" width="2.0" length="1.5" spacing="1.0"/>'),
    "expanding_square": ({"step": 0.5, "legs": 6},
                         '<FollowPattern pattern="expanding_square" step="0.5" legs="6"/>'),
    "waypoints": ({"points": "1.5,0; 1.5,1.2; 0.3,0.6"},
                  '<FollowPattern pattern="waypoints" points="1.5,0; 1.5,1.2; 0.3,0.6"/>'),
}
FLYLEGS = ('<FlyLeg direction="forward" distance="1.5"/><FlyLeg direction="left" distance="1.0"/>'
           '<FlyLeg direction="back" distance="1.0"/>',
           [Leg("forward", distance_m=1.5), Leg("left", distance_m=1.0), Leg("back", distance_m=1.0)])


def _tree(body: str, tmp_path) -> str:
    path = tmp_path / "pattern.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">'
                    f'<Sequence><TakeOff altitude="1.0"/>{body}<Land/></Sequence></BehaviorTree></root>')
    return str(path)


def corner_errors(body: str, legs: list[Leg], tmp_path, seed: int = 0, noise: str = "none") -> list[float]:
    """Distance from each planned corner (and the end) to the nearest point of the flown
    ground-truth path, metres."""
    path: list[tuple[float, float]] = []
    start: list[tuple[float, float]] = []

    def watch(tick) -> None:
        pose = tick.truth.drone
        if tick.context.odometry_position is not None and not start and tick.command.vx != 0:
            start.append((pose.x, pose.y))     # the first commanded tick: the pattern starts
        if start:
            path.append((pose.x, pose.y))

    mission = sim_mission(_tree(body, tmp_path), WORLD, seed=seed, noise=noise, observers=[watch])
    result = mission.run()
    assert result.status == "succeeded", result.reason
    flown = np.asarray(path)
    # The pattern starts where the drone hovered after take-off (heading 0: body = world).
    corners = polyline(legs, SPEED)[1:] + np.asarray(start[0])
    return [float(np.min(np.hypot(*(flown - c).T))) for c in corners]


@pytest.mark.parametrize("name", sorted(PATTERNS))
def test_pattern_corners_within_10_cm_without_noise(name, tmp_path):
    params, body = PATTERNS[name]
    legs = default_patterns().legs(name, **params)
    errors = corner_errors(body, legs, tmp_path)
    assert max(errors) <= 0.10, [round(e, 3) for e in errors]


def test_hand_written_flyleg_sequence_flies_its_polygon(tmp_path):
    body, legs = FLYLEGS
    errors = corner_errors(body, legs, tmp_path)
    assert max(errors) <= 0.10, [round(e, 3) for e in errors]


def test_square_corners_p95_within_20_cm_at_nominal_noise(tmp_path):
    params, body = PATTERNS["square"]
    legs = default_patterns().legs("square", **params)
    errors = [e for seed in range(3) for e in corner_errors(body, legs, tmp_path, seed=seed, noise="nominal")]
    assert np.percentile(errors, 95) <= 0.20, [round(e, 3) for e in errors]
