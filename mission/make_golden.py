"""`python -m mission.make_golden [OUT]`: write the small committed golden log
(tests/golden/cobot_search.mcap) that guards the log format from drifting: later versions
must still read and replay it, or say clearly which version wrote it.

It is a whole, replayable mission as users fly it: the `cobot_search` tree in the textured
`office` world, seed 0, at `nominal` noise, through the ARDrone 2.0 profile with one
change: its H.264 stream at 400 kbit/s instead of 1500, which keeps the file near 4 MB.
The replay needs none of this: the log carries its tree, config and profile.
(tests/golden/format1_forward_search.mcap is the golden log of format 1.1, kept so that
old logs stay readable.)"""

from __future__ import annotations

import sys
import tempfile
from importlib import resources
from pathlib import Path

import yaml
from mission.recording import record_mission
from mission.missions import sim_mission
from mission.worlds import resolve_world
from robots.sim.simulator import Scene

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden" / "cobot_search.mcap"
TREE, WORLD, SEED = "cobot_search", "office", 0
GOLDEN_BITRATE_KBPS = 400


def golden_profile_text() -> str:
    text = (resources.files("robots") / "platforms" / "ardrone2.yaml").read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    data["name"] = "ardrone2_golden"
    data["description"] = f"ARDrone 2.0 for the golden log: its H.264 stream at {GOLDEN_BITRATE_KBPS} kbit/s"
    data["camera"]["codec"]["bitrate_kbps"] = GOLDEN_BITRATE_KBPS
    return yaml.safe_dump(data, sort_keys=False)


def make_golden(out: str | Path = GOLDEN):
    out = Path(out)
    scene = Scene.build(resolve_world(WORLD))
    with tempfile.TemporaryDirectory() as tmp:
        profile = Path(tmp) / "ardrone2_golden.yaml"
        profile.write_text(golden_profile_text(), encoding="utf-8")
        mission = sim_mission(TREE, scene, seed=SEED, noise="nominal", profile=str(profile))
        if out.exists():
            out.unlink()
        result = record_mission(mission, out, golden="true",
                                note=f"the ARDrone 2.0 profile with its video at {GOLDEN_BITRATE_KBPS} kbit/s")
    return result


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else GOLDEN
    result = make_golden(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {result.status}, {result.ticks} ticks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
