"""Write mission/trees/*.xml from the Python builders: `python -m mission.trees_gen`."""

from __future__ import annotations

import sys
from pathlib import Path

from mission.builders import BUNDLED
from mission.missions import mission_registry
from mission.xml import export_tree


def main() -> int:
    folder = Path(__file__).parent / "trees"
    registry = mission_registry()
    for name, builder in BUNDLED.items():
        (folder / f"{name}.xml").write_text(export_tree(builder(), registry), encoding="utf-8")
        print(f"wrote {folder / name}.xml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
