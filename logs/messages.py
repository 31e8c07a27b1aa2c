"""The log format: topic names, our JSON Schemas (titled `cosearch.<Type>`) and the
conversions between the program's types and the JSON messages, both ways.

Everything the tree reads from the world is in these messages, exactly: JSON floats are
written with `repr` (Python's `json` does this) so they read back bit-identical, enums as
their string values, tuples as lists. The camera is the H.264 access units the decoder got
(foxglove.CompressedVideo, one per message), so decoding them again gives the same pixels.
Foxglove's own types (CompressedVideo, ImageAnnotations, FrameTransforms,
CameraCalibration, Log) are protobuf and built in `logs.recorder`.

/bt/status holds what changed on the tick (BT.CPP's loggers log transitions), with a full
snapshot on the first tick and on every tick whose video holds a keyframe, so a reader can
start there; `TreeStatusTracker` rebuilds every tick's full status.

FORMAT_VERSION names this layout of topics and fields; a reader that meets a newer major
version says so instead of misreading it. Format 1.x (raw frames on /camera/image, a full
status every tick) is still read."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from control import VelocityCommand
from perception import Detection
from robots.interfaces import CoBotState, CoBotStatus, FlightState, LinkStatus, NavData, Pose2D
from robots.sim.camera import CameraPose
from robots.sim.simulator import GroundTruth

# 1.1: navdata carries the link ages the supervisor acted on. 2.0: /camera/image is H.264
# (foxglove.CompressedVideo), /bt/status holds changes plus keyframe snapshots. 2.1:
# /perception/detections holds what the tree's vision found and says whether it looked
# (`looked`); a frame it did not look at is not detected (2.0 ran its own detectors on it).
FORMAT_VERSION = "2.1"

# Topics ------------------------------------------------------------------------------
IMAGE = "/camera/image"                        # H.264 access units (format 1.x: raw frames)
CALIBRATION = "/camera/calibration"
DETECTIONS = "/perception/detections"
ANNOTATIONS = "/perception/annotations"
CMD_VEL = "/control/cmd_vel"
BT_STATUS = "/bt/status"                       # written last in a tick: the tick is complete
NAVDATA = "/drone/navdata"
COBOT = "/cobot/status"
TF = "/tf"
TRUTH = "/sim/truth"
LOG = "/log"
LOCATED = "/map/located"                       # SceneUpdate: markers the mission put on the map
COVERAGE = "/map/coverage"                     # Grid: each search area's floor seen (RGBA cells)
CHART_STATUS = "/chart/status"                 # each StateChart node's configuration and transitions
SAFE_LANDING = "/mission/safe_landing"         # ends a tick flown after the tree stopped, in place of /bt/status

# Frame ids (tf tree: world -> cobot, world -> drone -> camera).
WORLD_FRAME = "world"
DRONE_FRAME = "drone"
COBOT_FRAME = "cobot"
CAMERA_FRAME = "camera"
LOCATED_FRAME_PREFIX = "located/"             # /tf child frame of a located marker: located/<marker>

# What happened to the tick's frame (NavData.frame).
FRAME_LOGGED = "logged"          # new access units on /camera/image; the frame is the last one decoded
FRAME_REPEATED = "repeated"      # nothing new arrived: the tree saw the previous frame again
FRAME_DROPPED = "dropped"        # the video dropped it: the tree saw None
FRAME_NOT_LOGGED = "not_logged"  # format 1.x light mode: the tree saw a frame the log does not hold
FRAME_STATES = (FRAME_LOGGED, FRAME_REPEATED, FRAME_DROPPED, FRAME_NOT_LOGGED)

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}


def _obj(title: str | None, props: dict[str, Any], description: str = "") -> dict[str, Any]:
    schema: dict[str, Any] = {"type": "object", "properties": props, "required": list(props)}
    if title:
        schema = {"title": title, **schema}
    if description:
        schema["description"] = description
    return schema


def _nullable(schema: dict[str, Any]) -> dict[str, Any]:
    return {"anyOf": [schema, {"type": "null"}]}


_DETECTION = _obj(None, {
    "marker": _STR, "u": _NUM, "v": _NUM, "area": _NUM,
    "bbox": {"type": "array", "items": _INT, "minItems": 4, "maxItems": 4},
    "confidence": _NUM, "kind": {"enum": ["colour", "aruco", "apriltag"]},
    "tag_id": _nullable(_INT),
    "corners": _nullable({"type": "array", "items": {"type": "array", "items": _NUM}}),
    "yaw": _nullable(_NUM),
})

SCHEMAS: dict[str, dict[str, Any]] = {
    "cosearch.Detections": _obj("cosearch.Detections", {
        "tick": _INT, "stamp_ns": _INT, "frame_stamp_ns": _INT, "looked": {"type": "boolean"},
        "markers": {"type": "object", "additionalProperties": {"type": "array", "items": _DETECTION}},
        "detections": {"type": "array", "items": _DETECTION},
    }, "What the tree's vision found in the tick's frame, per marker (best first) and all of them flat; "
       "looked is false (and nothing is listed) when no leaf looked at this frame."),
    "cosearch.VelocityCommand": _obj("cosearch.VelocityCommand", {
        "tick": _INT, "vx": _NUM, "vy": _NUM, "vz": _NUM, "yaw_rate": _NUM,
        "source": _STR, "hover": {"type": "boolean"},
    }, "The one normalised body-frame command of the tick and the node that issued it."),
    "cosearch.TreeStatus": _obj("cosearch.TreeStatus", {
        "tick": _INT, "root_status": _STR, "snapshot": {"type": "boolean"},
        "changes": {"type": "array", "items": _obj(None, {
            "path": _STR, "name": _STR, "type": _STR, "status": _STR, "feedback": _STR})},
        "running": {"type": "array", "items": _STR},
        "running_leaf": _STR,
    }, "The nodes whose status or feedback changed on the tick (every node, pre-order, when "
       "snapshot is true: the first tick and each video keyframe), and the running path from the root."),
    "cosearch.NavData": _obj("cosearch.NavData", {
        "tick": _INT, "frame_stamp_ns": _INT, "frame": {"enum": list(FRAME_STATES)},
        "altitude_m": _NUM, "battery_pct": _NUM, "state": {"enum": [s.value for s in FlightState]},
        "velocity": _nullable({"type": "array", "items": _NUM}),
        "attitude": _nullable({"type": "array", "items": _NUM}),
    }, "The drone's navdata as the tree read it, the frame's capture stamp and whether the frame was dropped."),
    "cosearch.CoBotStatus": _obj("cosearch.CoBotStatus", {
        "tick": _INT, "place": _nullable(_STR), "x": _NUM, "y": _NUM, "theta": _NUM,
        "state": {"enum": [s.value for s in CoBotState]},
    }, "The CoBot as the tree read it."),
    "cosearch.GroundTruth": _obj("cosearch.GroundTruth", {
        "tick": _INT, "stamp_ns": _INT,
        "drone": _obj(None, {k: _NUM for k in ("x", "y", "z", "yaw", "pitch", "roll")}),
        "drone_velocity": {"type": "array", "items": _NUM},
        "cobot": _obj(None, {"x": _NUM, "y": _NUM, "theta": _NUM}),
    }, "Simulation only: where everything really was (never read by the controller)."),
    "cosearch.ChartStatus": _obj("cosearch.ChartStatus", {
        "tick": _INT, "snapshot": {"type": "boolean"},
        "state": _STR,
        "charts": {"type": "object", "additionalProperties": _obj(None, {
            "active": {"type": "array", "items": _STR},
            "transitions": {"type": "array", "items": {"type": "array", "items": _STR}},
            "activities": {"type": "object", "additionalProperties": _STR}})},
    }, "Each StateChart node's active states (document order), `state` its innermost one (one line "
       "for a state timeline), the transitions taken on the tick "
       "(event, source, target) and its running activities' statuses: written when a chart changed, "
       "and every CHART_SNAPSHOT_TICKS as a snapshot."),
    "cosearch.SafeLanding": _obj("cosearch.SafeLanding", {
        "tick": _INT, "reason": _STR, "since_s": _NUM, "state": {"enum": [s.value for s in FlightState]},
    }, "A tick of the runner's safety landing, flown after the tree stopped (a signal, a time limit, a "
       "run-time error, the supervisor): the tree is not ticked, the drone is landed where it is. Written "
       "last in such a tick, in place of /bt/status, so a replay of the tree ends before it."),
}
CHART_SNAPSHOT_TICKS = 30          # a /chart/status snapshot a second at 30 fps

TOPIC_SCHEMAS = {
    DETECTIONS: "cosearch.Detections", CMD_VEL: "cosearch.VelocityCommand", BT_STATUS: "cosearch.TreeStatus",
    NAVDATA: "cosearch.NavData", COBOT: "cosearch.CoBotStatus", TRUTH: "cosearch.GroundTruth",
}


def parse_chart_transitions(message: dict[str, Any] | None) -> tuple[tuple[str, str, str, str], ...]:
    """The (chart, event, source, target) transitions of a /chart/status message."""
    if not message:
        return ()
    return tuple((name, *map(str, t)) for name, chart in sorted(message.get("charts", {}).items())
                 for t in chart.get("transitions", ()))


def dumps(message: dict[str, Any]) -> bytes:
    """Compact JSON; floats by repr, so they round-trip bit-exactly."""
    return json.dumps(message, separators=(",", ":")).encode("utf-8")


# Typed records the reader returns ------------------------------------------------------
@dataclass(frozen=True)
class NodeStatus:
    """One behaviour-tree node after a tick."""

    path: str          # names from the root, "/"-joined; "#2" marks a repeated sibling name
    name: str
    type: str
    status: str        # SUCCESS | FAILURE | RUNNING | INVALID
    feedback: str


@dataclass(frozen=True)
class TreeStatus:
    tick: int
    root_status: str
    nodes: tuple[NodeStatus, ...]
    running: tuple[str, ...]

    def by_path(self) -> dict[str, NodeStatus]:
        return {n.path: n for n in self.nodes}


# Tree -----------------------------------------------------------------------------------
def tree_nodes(root: Any) -> list[tuple[str, Any]]:
    """(path, node) for every node in pre-order. Paths identify a node across two builds
    of similar trees (the recorded one and an edited one) better than positions do."""
    out: list[tuple[str, Any]] = []

    def walk(node: Any, path: str) -> None:
        out.append((path, node))
        seen: dict[str, int] = {}
        for child in node.children:
            seen[child.name] = seen.get(child.name, 0) + 1
            suffix = f"#{seen[child.name]}" if seen[child.name] > 1 else ""
            walk(child, f"{path}/{child.name}{suffix}")

    walk(root, root.name)
    return out


class TreeIndex:
    """`tree_nodes` of one tree, walked once and reused every tick: a built tree keeps its
    shape (BT.CPP trees are fixed when loaded, and nothing of ours adds or removes children
    while a mission runs), so the recorder and the replay check walk it again only when
    handed another root."""

    def __init__(self) -> None:
        self._root: Any = None
        self._nodes: list[tuple[str, Any]] = []
        self._by_path: dict[str, Any] = {}

    def nodes(self, root: Any) -> list[tuple[str, Any]]:
        """(path, node) in pre-order, as `tree_nodes(root)`."""
        if root is not self._root:
            self._root, self._nodes = root, tree_nodes(root)
            self._by_path = dict(self._nodes)
        return self._nodes

    def by_path(self, root: Any) -> dict[str, Any]:
        """path -> node (read-only: shared between calls)."""
        self.nodes(root)
        return self._by_path


def _node_records(nodes: list[tuple[str, Any]]) -> list[dict[str, str]]:
    return [{"path": path, "name": node.name, "type": type(node).__name__, "status": node.status.name,
             "feedback": str(node.feedback_message or "")} for path, node in nodes]


def _running(root: Any) -> list[str]:
    running: list[str] = []
    node = root
    while node is not None and node.status.name == "RUNNING":
        running.append(node.name)
        node = next((c for c in node.children if c.status.name == "RUNNING"), None)
    return running


class TreeStatusLog:
    """Writes /bt/status: each tick's changed nodes, or every node when asked for a snapshot
    (the recorder asks on the first tick and on each video keyframe)."""

    def __init__(self) -> None:
        self._last: dict[str, dict[str, str]] = {}
        self._index = TreeIndex()

    def message(self, tick: int, root: Any, snapshot: bool) -> dict[str, Any]:
        nodes = _node_records(self._index.nodes(root))
        if snapshot or not self._last:
            changes, snapshot = nodes, True
        else:
            changes = [n for n in nodes if self._last.get(n["path"]) != n]
        self._last = {n["path"]: n for n in nodes}
        running = _running(root)
        return {"tick": tick, "root_status": root.status.name, "snapshot": snapshot, "changes": changes,
                "running": running, "running_leaf": running[-1] if running else ""}


class TreeStatusTracker:
    """Rebuilds every tick's full TreeStatus from /bt/status messages, in order: format 2
    changes and snapshots, or format 1.x full statuses (`nodes`)."""

    def __init__(self) -> None:
        self._nodes: dict[str, NodeStatus] | None = None

    def update(self, data: dict[str, Any]) -> TreeStatus:
        if "nodes" in data:                        # format 1.x: every node, every tick
            self._nodes = {}
            records = data["nodes"]
        elif data["snapshot"]:
            self._nodes = {}
            records = data["changes"]
        elif self._nodes is None:
            raise ValueError(f"tick {data['tick']}: /bt/status holds changes but no snapshot came before "
                             "them (the log does not start on a keyframe)")
        else:
            records = data["changes"]
        for n in records:
            self._nodes[n["path"]] = NodeStatus(n["path"], n["name"], n["type"], n["status"], n["feedback"])
        return TreeStatus(int(data["tick"]), str(data["root_status"]), tuple(self._nodes.values()),
                          tuple(data["running"]))


# Command --------------------------------------------------------------------------------
def command_message(tick: int, command: VelocityCommand, source: str) -> dict[str, Any]:
    return {"tick": tick, "vx": command.vx, "vy": command.vy, "vz": command.vz, "yaw_rate": command.yaw_rate,
            "source": source, "hover": command.is_hover}


def parse_command(data: dict[str, Any]) -> tuple[VelocityCommand, str]:
    # Values were saturated when first built; building again is the identity on them.
    return (VelocityCommand(float(data["vx"]), float(data["vy"]), float(data["vz"]), float(data["yaw_rate"])),
            str(data["source"]))


# NavData --------------------------------------------------------------------------------
def _floats(values: Any) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


def navdata_message(tick: int, nav: NavData, frame_stamp_ns: int, frame: str,
                    link: LinkStatus | None = None) -> dict[str, Any]:
    link = link or LinkStatus()
    return {"tick": tick, "frame_stamp_ns": int(frame_stamp_ns), "frame": frame,
            "altitude_m": float(nav.altitude_m), "battery_pct": float(nav.battery_pct), "state": nav.state.value,
            "velocity": _floats(nav.velocity), "attitude": _floats(nav.attitude),
            "link": {"navdata_age_s": float(link.navdata_age_s), "video_age_s": float(link.video_age_s)}}


def parse_link(data: dict[str, Any]) -> LinkStatus:
    """The link ages of a navdata message (fresh in logs older than format 1.1)."""
    link = data.get("link") or {}
    return LinkStatus(float(link.get("navdata_age_s", 0.0)), float(link.get("video_age_s", 0.0)))


def parse_navdata(data: dict[str, Any]) -> NavData:
    vel, att = data["velocity"], data["attitude"]
    return NavData(altitude_m=float(data["altitude_m"]), battery_pct=float(data["battery_pct"]),
                   state=FlightState(data["state"]),
                   velocity=None if vel is None else tuple(float(v) for v in vel),
                   attitude=None if att is None else tuple(float(v) for v in att))


# CoBot ----------------------------------------------------------------------------------
def cobot_message(tick: int, status: CoBotStatus) -> dict[str, Any]:
    return {"tick": tick, "place": status.place, "x": float(status.pose.x), "y": float(status.pose.y),
            "theta": float(status.pose.theta), "state": status.state.value}


def parse_cobot(data: dict[str, Any]) -> CoBotStatus:
    return CoBotStatus(place=data["place"], pose=Pose2D(float(data["x"]), float(data["y"]), float(data["theta"])),
                       state=CoBotState(data["state"]))


# Detections -----------------------------------------------------------------------------
def detections_message(tick: int, stamp_ns: int, frame_stamp_ns: int,
                       found: dict[str, tuple[Detection, ...]] | None) -> dict[str, Any]:
    """`found` is what the tree's vision found in the frame, None when no leaf looked."""
    markers = {name: [d.to_dict() for d in dets] for name, dets in (found or {}).items()}
    return {"tick": tick, "stamp_ns": stamp_ns, "frame_stamp_ns": int(frame_stamp_ns), "looked": found is not None,
            "markers": markers, "detections": [d for dets in markers.values() for d in dets]}


def detections_looked(data: dict[str, Any]) -> bool:
    """Whether the tree looked at the frame (logs before 2.1 detected every frame)."""
    return bool(data.get("looked", True))


def parse_detections(data: dict[str, Any]) -> dict[str, tuple[Detection, ...]]:
    return {name: tuple(Detection.from_dict(d) for d in dets) for name, dets in data["markers"].items()}


# Ground truth ---------------------------------------------------------------------------
def truth_message(tick: int, truth: GroundTruth) -> dict[str, Any]:
    d = truth.drone
    return {"tick": tick, "stamp_ns": int(truth.stamp_ns),
            "drone": {"x": float(d.x), "y": float(d.y), "z": float(d.z), "yaw": float(d.yaw),
                      "pitch": float(d.pitch), "roll": float(d.roll)},
            "drone_velocity": [float(v) for v in truth.drone_velocity],
            "cobot": {"x": float(truth.cobot.x), "y": float(truth.cobot.y), "theta": float(truth.cobot.theta)}}


def parse_truth(data: dict[str, Any]) -> GroundTruth:
    d, c = data["drone"], data["cobot"]
    return GroundTruth(int(data["stamp_ns"]), CameraPose(d["x"], d["y"], d["z"], d["yaw"], d["pitch"], d["roll"]),
                       tuple(float(v) for v in data["drone_velocity"]), Pose2D(c["x"], c["y"], c["theta"]))
