"""The `StateChart` tree node: runs an SCXML chart (mission/statechart.py) as one node of
a tree, its states' activities being cosearch nodes and trees.

Status rules: RUNNING while the chart runs; SUCCESS when it reaches a top-level `<final>`;
FAILURE when that final's id is `failed` or `failure`, or when an activity cannot be
built or the chart raises an error it does not handle. Halted, it halts its running
activities (innermost state last entered first) and stops the chart.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Leaf, Port, PortError
from behaviours.context import BATTERY_LOW_KEY, COBOT_STATUS_KEY, OBSERVATION_KEY, TIME_LOW_KEY
from mission.statechart import (FAILURE_FINALS, LINK_LOST_S, Activity, ChartDocument, ChartModel, load_chart_class,
                                read_chart)
from mission.bt import SubTree
from mission.xml.parse import TreeError
from robots.interfaces import CoBotState


class _Trace:
    """A python-statemachine listener: the transitions taken and the states left."""

    def __init__(self, node: "StateChart") -> None:
        self.node = node
        self.transitions: list[tuple[str, str, str]] = []

    def after_transition(self, event: Any, source: Any, target: Any) -> None:
        self.transitions.append((str(event) if event else "", source.id, target.id))

    def on_exit_state(self, state: Any) -> None:
        self.node._leave(state.id)


class StateChart(Leaf):
    """Run an SCXML statechart; its states' activities are cosearch nodes and trees.

    Ports: src (the .scxml file, relative to the tree file that names it). Sends the chart
    the mission's events each tick (marker.<m>.seen|lost, battery.low|ok, time.low,
    link.lost|ok, cobot.arrived|failed), ticks the active states' activities and sends
    done.invoke.<id> / error.invoke.<id> as they finish. Reads @observation,
    @cobot_status, @battery_low, @time_low; guards read the blackboard. RUNNING while the
    chart runs, SUCCESS at a top-level final state, FAILURE at one named failed or
    failure. Each tick's configuration and transitions are kept for the log
    (MissionContext.charts)."""

    PORTS = (Port("src", str, description="the .scxml chart, relative to the tree file"),)
    RUNS_CHART = True       # mission.xml.load_charts loads it with the tree's registry and loader

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        self.document: ChartDocument | None = None
        self._class: Any = None
        self._machine: Any = None
        self._running: dict[str, Behaviour] = {}     # activity id -> node
        self._finished: set[str] = set()
        self._seen: dict[str, bool] = {}
        self._flags: dict[str, bool] = {}

    # Loading ------------------------------------------------------------------------------
    def chart_path(self) -> Path:
        """The chart file: `src` relative to the tree file this node was read from."""
        src = Path(self.raw_port("src"))
        where = getattr(self, "bt_source", None)
        if not src.is_absolute() and where:
            return Path(where.rsplit(":", 1)[0]).parent / src
        return src

    def load(self, registry: Any, text: str | None = None,
             load_tree: Callable[..., Behaviour] | None = None) -> ChartDocument:
        """Read and check the chart (from `text` when a log carries it) and build every
        activity once, so a bad src or param fails now, with the chart's file and line.
        `load_tree(path, registry, tree_id)` builds an activity that is a tree file
        (mission.xml.load_charts gives its own)."""
        path = self.chart_path()
        self.document = read_chart(text, str(path)) if text is not None else read_chart(path)
        self.chart_text = self.document.original
        self._class = load_chart_class(self.document)
        self._registry = registry
        self._load_tree = load_tree
        # Built once now: a bad src or port fails here; the runner reads what they search for.
        self._prototypes = [self._build(a) for acts in self.document.activities.values() for a in acts]
        return self.document

    def activity_nodes(self) -> list[Behaviour]:
        """One built instance of every activity (what the chart's states can run)."""
        return list(getattr(self, "_prototypes", []))

    def _build(self, activity: Activity) -> Behaviour:
        where = f"{self.document.source}: line {activity.line}"
        src = activity.src
        try:
            if src.startswith("node:"):
                node_id = src[len("node:"):]
                if node_id not in self._registry:
                    raise TreeError(f"{where}: invoke src {src!r}: unknown node {node_id!r}")
                node = self._registry.get(node_id).build(activity.id, [], dict(activity.params))
            else:
                if self._load_tree is None:
                    raise TreeError(f"{where}: invoke src {src!r}: a tree file is built by the tree loader; load "
                                    "the chart with mission.xml (load_tree or load_charts)")
                file, _, tree_id = src.partition("#")
                path = Path(file) if Path(file).is_absolute() else Path(self.document.source).parent / file
                inner = self._load_tree(path, self._registry, tree_id or None)
                node = SubTree(tree_id or path.stem, inner, name=activity.id, **activity.params)
        except PortError as exc:
            raise TreeError(f"{where}: {exc}") from None
        except TreeError as exc:
            if str(exc).startswith(where):
                raise
            raise TreeError(f"{where}: invoke src {src!r}: {exc}") from None
        node.parent = self            # its blackboard scope is this node's
        if src.startswith("node:"):   # where it was written, for a run-time error (a tree file's nodes have theirs)
            node.bt_source = f"{self.document.source}:{activity.line}"  # type: ignore[attr-defined]
        return node

    def _note_failure(self, node: Behaviour) -> None:
        """Keep why an activity failed when it found the drone in the wrong flight state
        (known only in flight): the chart's failure then names the node, file and line."""
        failed = [n for n in node.iterate() if not n.children and n.status == Status.FAILURE]
        leaf = failed[-1] if failed else None
        check = getattr(leaf, "failed_on_flight_state", None)
        if leaf is not None and check is not None and check():
            written = getattr(leaf, "bt_source", None)
            where = f"{written}: " if written else ""
            self._flight_failure = f"{where}{leaf.name}: {leaf.feedback_message}"

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self._setup_kwargs = kwargs
        if self.document is None:
            raise TreeError(f"StateChart {self.name!r}: its chart is not loaded: mission.xml.load_charts(root, "
                            "registry) loads a tree built in Python (sim_mission and hardware_mission do)")

    # Running ------------------------------------------------------------------------------
    def initialise(self) -> None:
        self._running, self._finished, self._seen, self._flags = {}, set(), {}, {}
        self._flight_failure: str | None = None
        self._trace = _Trace(self)
        self._machine = self._class(model=ChartModel(self), listeners=[self._trace])
        self._record()

    def update(self) -> Status:
        for event in self._mission_events():
            self._send(event)
        done: list[str] = []
        for state in self._active_in_order():
            for activity in self.document.activities.get(state, []):
                if activity.id in self._finished:
                    continue
                node = self._running.get(activity.id)
                if node is None:
                    node = self._running[activity.id] = self._build(activity)
                    for inner in node.iterate():        # as py_trees' BehaviourTree.setup does
                        inner.setup(**self._setup_kwargs)
                node.tick_once()
                if node.status == Status.FAILURE:
                    self._note_failure(node)
                if node.status in (Status.SUCCESS, Status.FAILURE):
                    self._finished.add(activity.id)
                    del self._running[activity.id]
                    done.append(("done.invoke." if node.status == Status.SUCCESS else "error.invoke.") + activity.id)
        for event in done:
            self._send(event)
        self._record()
        if self._machine.is_terminated:
            finals = [s.id for s in self._machine.configuration]
            failed = any(f in FAILURE_FINALS for f in finals)
            self.feedback_message = f"chart ended in {', '.join(finals)}"
            if failed and self._flight_failure:
                self.feedback_message += f" ({self._flight_failure})"
            return Status.FAILURE if failed else Status.SUCCESS
        self.feedback_message = "in " + ", ".join(self._active_in_order())
        return Status.RUNNING

    def halt(self) -> None:
        for activity_id in reversed(list(self._running)):
            self._running[activity_id].stop(Status.INVALID)
        self._running = {}
        engine = getattr(self._machine, "_engine", None)
        if engine is not None:
            engine.stop()

    def _send(self, event: str) -> None:
        if not self._machine.is_terminated:
            self._machine.send(event)

    def _leave(self, state: str) -> None:
        """A state was exited: halt its activities, and let them run afresh on re-entry."""
        for activity in self.document.activities.get(state, []):
            node = self._running.pop(activity.id, None)
            if node is not None and node.status == Status.RUNNING:
                node.stop(Status.INVALID)
            self._finished.discard(activity.id)

    def _active_in_order(self) -> list[str]:
        """The active states, in document order (the order activities tick in)."""
        active = {s.id for s in self._machine.configuration}
        # configuration holds the atomic states; their ancestors are active too
        for state in list(self._machine.configuration):
            parent = state.parent
            while parent is not None:
                active.add(parent.id)
                parent = parent.parent
        return [s for s in self.document.states if s in active]

    def _mission_events(self) -> list[str]:
        events = []
        obs = self.read_key(OBSERVATION_KEY, None)
        for marker in self.document.markers:
            seen = obs is not None and obs.frame is not None and self.detect(marker) is not None
            if seen != self._seen.get(marker, False):
                events.append(f"marker.{marker}.{'seen' if seen else 'lost'}")
            self._seen[marker] = seen
        flags = {"battery": bool(self.read_key(BATTERY_LOW_KEY, False)),
                 "time": bool(self.read_key(TIME_LOW_KEY, False)),
                 "link": obs is not None and getattr(self.context, "drone", None) is not None
                 and self.context.drone.link().navdata_age_s > LINK_LOST_S}
        cobot = self.read_key(COBOT_STATUS_KEY, None)
        flags["cobot_arrived"] = cobot is not None and cobot.state == CoBotState.ARRIVED
        flags["cobot_failed"] = cobot is not None and cobot.state == CoBotState.FAILED
        names = {"battery": ("battery.low", "battery.ok"), "time": ("time.low", None),
                 "link": ("link.lost", "link.ok"), "cobot_arrived": ("cobot.arrived", None),
                 "cobot_failed": ("cobot.failed", None)}
        for key, (rise, fall) in names.items():
            before = self._flags.get(key, False)
            if flags[key] != before:
                event = rise if flags[key] else fall
                if event:
                    events.append(event)
            self._flags[key] = flags[key]
        return events

    def detect(self, marker: str):
        obs = self.read_key(OBSERVATION_KEY)
        return self.context.vision.get(marker, obs.frame, obs.stamp_ns)

    def _record(self) -> None:
        """This tick's configuration and transitions, for /chart/status."""
        charts = getattr(self.context, "charts", None)
        if charts is None:
            return
        atomic = {s.id for s in self._machine.configuration if not getattr(s, "states", None)}
        charts[self.name] = {"active": self._active_in_order(), "transitions": list(self._trace.transitions),
                             "atomic": [s for s in self.document.states if s in atomic],
                             "activities": {a: n.status.value for a, n in self._running.items()},
                             "stamp_ns": self.now_ns() if self.now_ns is not None else 0}
        self._trace.transitions.clear()
