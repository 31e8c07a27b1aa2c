"""Statecharts (W3C SCXML) composed with the behaviour trees: reading and checking a
chart, and its datamodel. The `StateChart` tree node (mission/statechart_node.py) runs a
chart, and a chart state's activity is a cosearch leaf or tree.

Status rules of the `StateChart` node (port `src`: the .scxml file, relative to the tree
file): each tick it sends the chart the tick's mission events, ticks the activities of
its active states, and sends their completions. RUNNING while the chart runs; SUCCESS
when it reaches a top-level `<final>`, FAILURE when that final state's id is `failed`
(or `failure`). Halting it halts the running activities and stops the chart (the chart's
own `onexit` handlers do not run: the engine has no external exit).

The statechart semantics (compound, parallel and history states, document order,
exit-before-entry, `done.state.*`, guards) are python-statemachine's (3.x), loaded from the
SCXML with its restricted expression evaluator; cosearch adds only what a chart needs to
fly:

- **Activities**: `<invoke type="cosearch" id="leg1" src="node:FlyLeg">` with
  `<param name="distance" expr="2.0"/>` (a literal: number, 'text', true/false) runs a
  registered node with those ports while the state is active; `src="tree.xml"` or
  `src="tree.xml#TreeID"` runs a tree (params are its SubTree remapping: a literal, or
  '{key}'). Ticked once per tick while its state is active, in document order; its SUCCESS
  sends `done.invoke.<id>`, its FAILURE `error.invoke.<id>` (matched by `error`); leaving
  the state halts it.
- **Mission events**: `marker.<name>.seen` / `marker.<name>.lost` (for the markers the
  chart's transitions name), `battery.low` / `battery.ok` (@battery_low), `time.low`
  (@time_low), `link.lost` / `link.ok` (no navdata for LINK_LOST_S), `cobot.arrived` /
  `cobot.failed`. Sent in that order, before the activities tick.
- **Guards** read the blackboard: a bare name is the key in the node's scope (a SubTree's,
  or the root's), then the root's `@name`; `<data>` of the chart's datamodel are its own.
"""

from __future__ import annotations

import ast
import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from behaviours.base import PortError
from mission.xml.parse import TreeError, XmlElement, parse_xml, read_source

SCXML_NS = "{http://www.w3.org/2005/07/scxml}"
INVOKE_TYPE = "cosearch"
FAILURE_FINALS = ("failed", "failure")
LINK_LOST_S = 1.0          # navdata older than this is a lost link (the supervisor's default timeout)
STATE_TAGS = ("state", "parallel", "final")


@dataclass(frozen=True)
class Activity:
    """A state's cosearch activity: what to run (src) with which ports (params)."""

    state: str
    id: str
    src: str
    params: dict[str, Any]
    line: int


@dataclass
class ChartDocument:
    """A checked SCXML chart: the SCXML the engine loads (cosearch's invokes taken out),
    the activities per state, and what the validation learned."""

    source: str
    text: str                                       # the SCXML without cosearch invokes
    name: str
    original: str = ""                              # the file as read (attached to logs)
    activities: dict[str, list[Activity]] = field(default_factory=dict)
    states: dict[str, int] = field(default_factory=dict)        # id -> line
    markers: tuple[str, ...] = ()                   # markers whose events the chart uses
    events: tuple[str, ...] = ()


def _tag(element: XmlElement) -> str:
    return element.tag[len(SCXML_NS):] if element.tag.startswith(SCXML_NS) else element.tag


def _serialise(element: XmlElement) -> str:
    """The element as XML text (attributes and text escaped; comments are gone)."""
    attrs = "".join(f' {k}="{html.escape(v, quote=True)}"' for k, v in element.attrs.items())
    name = _tag(element) if element.tag.startswith(SCXML_NS) else element.tag
    xmlns = ' xmlns="http://www.w3.org/2005/07/scxml"' if _tag(element) == "scxml" else ""
    inner = html.escape(element.text.strip(), quote=False) + "".join(_serialise(c) for c in element.children)
    return f"<{name}{xmlns}{attrs}>{inner}</{name}>" if inner else f"<{name}{xmlns}{attrs}/>"


def literal(expr: str, where: str) -> Any:
    """A <param expr> as a Python value: a number, 'text', true/false/null (TreeError else)."""
    text = {"true": "True", "false": "False", "null": "None"}.get(expr.strip(), expr.strip())
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        raise TreeError(f"{where}: expected a literal (a number, 'text', true or false), got {expr!r}") from None


def chart_outline(doc: ChartDocument) -> str:
    """The chart as an indented outline: each state (parallel, final, history marked), its
    activity and its transitions, in document order."""
    from defusedxml.ElementTree import fromstring

    root = fromstring(doc.text)
    lines = [f"statechart {doc.name!r} ({doc.source})"]

    def walk(element, depth: int) -> None:
        for child in element:
            tag = child.tag.replace(SCXML_NS, "")
            pad = "    " * depth
            if tag in STATE_TAGS or tag == "history":
                kind = "" if tag == "state" else f" [{tag}]"
                lines.append(f"{pad}{child.get('id')}{kind}")
                for activity in doc.activities.get(child.get("id"), []):
                    params = " ".join(f"{k}={v!r}" for k, v in activity.params.items())
                    lines.append(f"{pad}    runs {activity.src} as {activity.id!r}" + (f" ({params})" if params else ""))
                walk(child, depth + 1)
            elif tag == "transition":
                on = child.get("event") or "(eventless)"
                cond = f" if {child.get('cond')}" if child.get("cond") else ""
                lines.append(f"{pad}{on}{cond} -> {child.get('target', '(internal)')}")

    walk(root, 1)
    return "\n".join(lines) + "\n"


def chart_dot(doc: ChartDocument) -> str:
    """The chart as Graphviz DOT: compound states as clusters (parallel ones dashed), atomic
    states as boxes with their activity, finals as double circles, transitions as edges
    labelled with their event (and condition)."""
    from defusedxml.ElementTree import fromstring

    root = fromstring(doc.text)
    out = [f'digraph "{doc.name}" {{', "  compound=true; rankdir=LR; node [fontname=Helvetica, fontsize=10];",
           "  edge [fontname=Helvetica, fontsize=9];"]
    anchor: dict[str, str] = {}       # a compound state's edges attach to its first atomic descendant
    edges: list[str] = []

    def quote(text: str) -> str:
        return '"' + text.replace('"', r'\"') + '"'

    def walk(element, depth: int) -> str | None:
        first = None
        pad = "  " * depth
        for child in element:
            tag = child.tag.replace(SCXML_NS, "")
            if tag not in STATE_TAGS and tag != "history":
                continue
            sid = child.get("id")
            inner = [c for c in child if c.tag.replace(SCXML_NS, "") in STATE_TAGS]
            if inner:
                style = "dashed" if tag == "parallel" else "rounded"
                out.append(f"{pad}subgraph {quote('cluster_' + sid)} {{ label={quote(sid)}; style={style};")
                anchor[sid] = walk(child, depth + 1) or sid
                out.append(f"{pad}}}")
            else:
                acts = doc.activities.get(sid, [])
                label = sid + "".join(f"\\n{a.src}" for a in acts)
                shape = "doublecircle" if tag == "final" else "circle" if tag == "history" else "box"
                out.append(f"{pad}{quote(sid)} [label={quote(label)}, shape={shape}, style=rounded];")
                anchor[sid] = sid
            first = first or anchor[sid]
            for t in child:
                if t.tag.replace(SCXML_NS, "") != "transition" or not t.get("target"):
                    continue
                label = (t.get("event") or "") + (f" [{t.get('cond')}]" if t.get("cond") else "")
                for target in t.get("target").split():
                    edges.append((sid, target, label))
        return first

    walk(root, 1)
    for source, target, label in edges:
        a, b = anchor.get(source, source), anchor.get(target, target)
        extra = (f", ltail={quote('cluster_' + source)}" if a != source else "") + \
                (f", lhead={quote('cluster_' + target)}" if b != target else "")
        out.append(f"  {quote(a)} -> {quote(b)} [label={quote(label)}{extra}];")
    return "\n".join(out + ["}"]) + "\n"


def read_chart(path_or_text: str | Path, source: str | None = None) -> ChartDocument:
    """Read and check an SCXML chart (a path, or the text with `source`); TreeError with
    file and line for: not SCXML, a missing or unknown initial state, a transition to an
    unknown state, a duplicate id, a state no transition reaches, an eventless
    unconditional loop, a delayed <send> (mission time is the tree's), an invoke that is
    not cosearch's or has no src."""
    name, content = read_source(path_or_text, source)
    root = parse_xml(name, content)
    original = content.decode("utf-8", "replace") if isinstance(content, bytes) else content
    if _tag(root) != "scxml":
        raise TreeError(f"{name}: line {root.line}: expected an <scxml> document, got <{_tag(root)}>")
    doc = ChartDocument(source=name, text="", name=root.attrs.get("name") or Path(name).stem, original=original)
    parents: dict[str, str | None] = {}
    transitions: list[tuple[str, XmlElement]] = []

    def walk(element: XmlElement, parent: str | None) -> None:
        for child in list(element.children):
            tag = _tag(child)
            if tag in STATE_TAGS or tag == "history":
                sid = child.attrs.get("id")
                if not sid:
                    raise TreeError(f"{name}: line {child.line}: <{tag}> needs an id")
                if sid in doc.states:
                    raise TreeError(f"{name}: line {child.line}: state id {sid!r} is used twice "
                                    f"(first on line {doc.states[sid]})")
                doc.states[sid] = child.line
                parents[sid] = parent
                walk(child, sid)
            elif tag == "transition":
                transitions.append((parent or "", child))
            elif tag == "invoke":
                _take_invoke(doc, element, child, parent)
            elif tag == "send" and ("delay" in child.attrs or "delayexpr" in child.attrs):
                raise TreeError(f"{name}: line {child.line}: a delayed <send> runs on wall time; a chart runs on "
                                "the mission's clock: fly a Hover activity and transition on its done.invoke")
            else:
                walk(child, parent)

    walk(root, None)
    _check_graph(doc, root, parents, transitions)
    doc.text = _serialise(root)
    events = sorted({e for _, t in transitions for e in t.attrs.get("event", "").split()})
    doc.events = tuple(events)
    doc.markers = tuple(sorted({e.split(".")[1] for e in events if e.startswith("marker.") and e.count(".") >= 2}))
    return doc


def _take_invoke(doc: ChartDocument, state: XmlElement, invoke: XmlElement, parent: str | None) -> None:
    where = f"{doc.source}: line {invoke.line}"
    if invoke.attrs.get("type") != INVOKE_TYPE:
        raise TreeError(f"{where}: <invoke> of type {invoke.attrs.get('type')!r}: a chart's activities are "
                        f"type=\"{INVOKE_TYPE}\" (a cosearch node or tree)")
    src = invoke.attrs.get("src", "")
    if not src:
        raise TreeError(f"{where}: <invoke type=\"cosearch\"> needs src: node:ID, tree.xml or tree.xml#TreeID")
    if parent is None:
        raise TreeError(f"{where}: an <invoke> belongs inside a state")
    params: dict[str, Any] = {}
    for p in invoke.children:
        if _tag(p) != "param":
            continue
        key = p.attrs.get("name", "")
        if not key:
            raise TreeError(f"{doc.source}: line {p.line}: <param> needs a name")
        if "expr" in p.attrs:
            params[key] = literal(p.attrs["expr"], f"{doc.source}: line {p.line}: param {key!r}")
        elif "location" in p.attrs:
            params[key] = "{" + p.attrs["location"] + "}"
        else:
            raise TreeError(f"{doc.source}: line {p.line}: <param> needs expr (a literal) or location (a key)")
    activity = Activity(parent, invoke.attrs.get("id") or f"{parent}.activity", src, params, invoke.line)
    doc.activities.setdefault(parent, []).append(activity)
    state.children.remove(invoke)


def _check_graph(doc: ChartDocument, root: XmlElement, parents: dict[str, str | None],
                 transitions: list[tuple[str, XmlElement]]) -> None:
    name = doc.source
    if not doc.states:
        raise TreeError(f"{name}: line {root.line}: the chart has no states")
    reached: set[str] = set()
    eventless: dict[str, list[str]] = {}

    def initial_of(element: XmlElement, owner: str) -> None:
        first = element.attrs.get("initial")
        children = [c for c in element.children if _tag(c) in STATE_TAGS]
        if first is not None:
            for target in first.split():
                if target not in doc.states:
                    raise TreeError(f"{name}: line {element.line}: initial state {target!r} of {owner} is not a "
                                    f"state of the chart (its states: {', '.join(doc.states)})")
                reached.add(target)
        elif children:
            reached.add(children[0].attrs["id"])
        for child in children:
            if _tag(child) == "parallel":
                reached.update(c.attrs["id"] for c in child.children if _tag(c) in STATE_TAGS)
            initial_of(child, f"state {child.attrs['id']!r}")

    initial_of(root, "the chart")
    for source, t in transitions:
        targets = t.attrs.get("target", "").split()
        for target in targets:
            if target not in doc.states:
                raise TreeError(f"{name}: line {t.line}: transition from {source or 'the chart'!r} to unknown state "
                                f"{target!r} (its states: {', '.join(doc.states)})")
            reached.add(target)
        if not t.attrs.get("event") and "cond" not in t.attrs and targets:
            eventless.setdefault(source, []).extend(targets)
    # A state's ancestors are active with it: reaching a child reaches its parents.
    for sid in list(reached):
        parent = parents.get(sid)
        while parent is not None:
            reached.add(parent)
            parent = parents.get(parent)
    # ... and entering a compound state enters its initial child, recursively (done above).
    unreachable = [s for s in doc.states if s not in reached and not _inside_reached(s, parents, reached, doc)]
    if unreachable:
        sid = unreachable[0]
        raise TreeError(f"{name}: line {doc.states[sid]}: state {sid!r} is never entered: no transition or "
                        "initial attribute leads to it")
    loop = _cycle(eventless)
    if loop:
        raise TreeError(f"{name}: line {doc.states[loop[0]]}: the eventless transitions "
                        f"{' -> '.join(loop + [loop[0]])} loop without an event or a condition: the chart would "
                        "never wait for the next tick")


def _inside_reached(sid: str, parents: dict[str, str | None], reached: set[str], doc: ChartDocument) -> bool:
    """A history pseudo-state counts as reached when its parent is."""
    return sid.endswith("history") and parents.get(sid) in reached


def _cycle(edges: dict[str, list[str]]) -> list[str] | None:
    """A cycle in the eventless, unconditional transitions, as its states in order."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in edges.get(node, []):
            if state.get(nxt) == 1:
                return path[path.index(nxt):]
            if state.get(nxt) is None:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return None

    for node in list(edges):
        if state.get(node) is None:
            found = visit(node)
            if found:
                return found
    return None


def load_chart_class(doc: ChartDocument):
    """The python-statemachine StateChart class of a checked chart (restricted evaluator)."""
    from statemachine.exceptions import InvalidDefinition
    from statemachine.io import load

    try:
        return load(doc.text, format="scxml", name=doc.name)
    except (InvalidDefinition, ValueError, TypeError) as exc:
        raise TreeError(f"{doc.source}: line 1: {' '.join(str(exc).split())[:300]}") from None


class ChartModel:
    """The chart's datamodel: its own <data>, then the blackboard (read-only)."""

    def __init__(self, node: "StateChart") -> None:
        object.__setattr__(self, "_node", node)
        object.__setattr__(self, "_data", {})

    def __getattr__(self, name: str) -> Any:
        data = object.__getattribute__(self, "_data")
        if name in data:
            return data[name]
        node = object.__getattribute__(self, "_node")
        for key in (name, "@" + name):
            try:
                return node.read_key(key)
            except (PortError, KeyError, AttributeError):
                continue
        raise AttributeError(name)

    def __setattr__(self, name: str, value: Any) -> None:
        object.__getattribute__(self, "_data")[name] = value


__all__ = ["Activity", "ChartDocument", "ChartModel", "chart_dot", "chart_outline", "load_chart_class", "read_chart"]
