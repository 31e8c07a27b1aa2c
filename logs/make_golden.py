"""`python -m logs.make_golden [OUT]`: write the small committed golden log
(tests/golden/forward_search.mcap) that guards the log format from drifting: later
versions must still read and replay it, or say clearly which version wrote it.

It is a whole, replayable (lossless) mission kept to about 2 MB: the `forward_search` tree
in the `paper` world, seed 3, with the floor and the CoBot's deck painted flat (markers
kept, as solid colours) and a golden platform profile: the ARDrone 2.0 whose `nominal`
level keeps drift, latency jitter, dropped and frozen frames but adds no sensor noise,
blur or exposure drift, so raw frames compress ~100x. The replay needs none of this: the
log carries its tree, config and profile."""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import yaml

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden" / "forward_search.mcap"
TREE, WORLD, SEED = "forward_search", "paper", 3


def flatten(plane):
    """A TexturedPlane painted flat: the background its median colour, each marker-like
    region (far from it) its own median colour."""
    img = plane.image
    median = np.median(img.reshape(-1, 3), axis=0).astype(np.int16)
    keep = (np.abs(img.astype(np.int16) - median).sum(-1) > 60).astype(np.uint8)
    keep = cv2.morphologyEx(keep, cv2.MORPH_OPEN, np.ones((9, 9), np.uint8))
    out = np.empty_like(img)
    out[:] = median.astype(np.uint8)
    count, labels = cv2.connectedComponents(keep)
    for k in range(1, count):
        sel = labels == k
        out[sel] = np.median(img[sel], axis=0).astype(np.uint8)
    return dataclasses.replace(plane, image=out)


def golden_profile_text() -> str:
    text = (resources.files("robots") / "platforms" / "ardrone2.yaml").read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    data["name"] = "ardrone2_golden"
    data["description"] = "ARDrone 2.0 for the golden log: drift, latency and frame drops, no pixel noise"
    data["noise"]["nominal"].update(sensor_sigma=0.0, motion_blur=False, exposure_drift=0.0,
                                    drop_rate=0.03, freeze_rate=0.02)
    return yaml.safe_dump(data, sort_keys=False)


def make_golden(out: str | Path = GOLDEN):
    from logs.recorder import record_mission
    from mission.missions import sim_mission
    from mission.worlds import resolve_world
    from robots.sim.simulator import Scene

    out = Path(out)
    scene = Scene.build(resolve_world(WORLD))
    scene = dataclasses.replace(scene, floor=flatten(scene.floor), deck=flatten(scene.deck))
    with tempfile.TemporaryDirectory() as tmp:
        profile = Path(tmp) / "ardrone2_golden.yaml"
        profile.write_text(golden_profile_text(), encoding="utf-8")
        mission = sim_mission(TREE, scene, seed=SEED, noise="nominal", profile=str(profile))
        if out.exists():
            out.unlink()
        result = record_mission(mission, out, golden="true",
                                note="floor and deck painted flat, no pixel noise: a small lossless log")
    return result


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else GOLDEN
    result = make_golden(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {result.status}, {result.ticks} ticks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
