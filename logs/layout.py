"""The Foxglove layout shipped with cosearch (logs/foxglove_layout.json): the bottom
camera with the detections drawn over it, the cmd_vel plot, the behaviour tree's state
transitions, a 3-D view of the tf tree, and the mission's log.

Built with foxglove-sdk's `foxglove.layouts` so it stays in its schema;
`python -m logs.layout` rewrites the JSON. In the Foxglove app: Layouts -> Import from
file -> logs/foxglove_layout.json, then open an .mcap (or the live connection)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from logs import messages as m

LAYOUT = Path(__file__).resolve().parent / "foxglove_layout.json"


def foxglove_layout() -> fl.Layout:
    camera = fl.ImagePanel(config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic=m.IMAGE, calibration_topic=m.CALIBRATION,
        annotations={m.ANNOTATIONS: fl.ImageAnnotationSettings(visible=True)})))
    cmd_vel = fl.PlotPanel(config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f"{m.CMD_VEL}.{axis}", label=axis) for axis in ("vx", "vy", "vz", "yaw_rate")]))
    tree = fl.StateTransitionsPanel(config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value=f"{m.BT_STATUS}.running_leaf", label="running leaf"),
        fl.StateTransitionsSeries(value=f"{m.BT_STATUS}.root_status", label="tree"),
        fl.StateTransitionsSeries(value=f"{m.CMD_VEL}.source", label="command from"),
        fl.StateTransitionsSeries(value=f"{m.NAVDATA}.state", label="flight state"),
        fl.StateTransitionsSeries(value=f"{m.COBOT}.state", label="CoBot"),
        fl.StateTransitionsSeries(value=f"{m.CHART_STATUS}.state", label="statechart")]))
    # The 3-D scene: /tf frames, the markers a mission put on the building map, and the
    # floor each area's search has seen (green) and not yet (red).
    scene = fl.ThreeDeePanel(config=fl.ThreeDeeConfig(
        follow_tf=m.WORLD_FRAME, topics={
            m.LOCATED: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            m.COVERAGE: fl.BaseRendererGridTopicSettings(visible=True, color_mode="rgba-fields")}))
    log = fl.LogPanel()
    left = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=camera), fl.SplitItem(proportion=2, content=scene)])
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=cmd_vel), fl.SplitItem(proportion=2, content=tree),
        fl.SplitItem(proportion=1, content=log)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=left), fl.SplitItem(proportion=1, content=right)]))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else LAYOUT
    text = json.dumps(json.loads(foxglove_layout().to_json()), indent=2) + "\n"
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
