"""A Groot2 publisher for a cosearch mission, as BehaviorTree.CPP 4.10's Groot2Publisher
serves one (src/loggers/groot2_publisher.cpp), on pyzmq: Groot2 connects, shows the tree,
colours its nodes as they run, reads the blackboards, sets breakpoints and replaces nodes.

* A REP socket on `port` (default 1667) answers requests (mission.groot2.protocol); a PUB
  socket on `port + 1` announces each breakpoint reached. Both bind 127.0.0.1 unless told
  otherwise: BT.CPP binds every interface, which gives anyone on the network the tree, its
  blackboards and the power to stop or fail nodes of a flying drone.
* Hooks run in the tick (the mission thread): a breakpoint holds the tick at its node
  until Groot2 unlocks it; a replacement makes the node return a status without running.
  While a breakpoint holds, the runner's `pause` and `resume` callbacks run (the tick
  watchdog stands down; in simulation the world waits with the tick, since simulated
  time only passes between ticks; on a real drone the supervisor's watch hovers it).
* A client that sends nothing for `heartbeat_s` (5 s, as BT.CPP) has its hooks disabled,
  which releases a held breakpoint; they are enabled again when it talks again.
* Recording: transitions are kept (at most 1000) from "start" to "stop" and handed over by
  GET_TRANSITIONS, stamped in µs of mission time since the recording began.
"""

from __future__ import annotations

import json
import random
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import Any

import msgpack
import py_trees
import zmq
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import scope_of
from mission.groot2.protocol import (Hook, ProtocolError, RequestHeader, RequestType, parse_json, reply_header,
                                     STATUS_NAMES, transitions_body, tree_uuid)
from mission.groot2.status import FAILURE, SUCCESS, StatusTracker
from mission.groot2.tree import GrootTree
from robots.errors import CosearchError

__all__ = ["DEFAULT_PORT", "LOOPBACK", "Groot2Error", "Groot2Publisher", "blackboard_values"]

DEFAULT_PORT = 1667
LOOPBACK = "127.0.0.1"
HEARTBEAT_S = 5.0              # BT.CPP's max_heartbeat_delay
RECORDING_CAP = 1000           # BT.CPP keeps the newest 1000 transitions
_BREAKPOINT, _REPLACE = 0, 1
SKIPPED = STATUS_NAMES["SKIPPED"]     # a hook's answer meaning "run the node as usual"
_HANDLERS = {RequestType.FULLTREE: "_full_tree", RequestType.STATUS: "_status", RequestType.BLACKBOARD: "_blackboard",
             RequestType.HOOK_INSERT: "_hook_insert", RequestType.BREAKPOINT_UNLOCK: "_breakpoint_unlock",
             RequestType.HOOK_REMOVE: "_hook_remove", RequestType.HOOKS_DUMP: "_hooks_dump",
             RequestType.REMOVE_ALL_HOOKS: "_remove_all_hooks", RequestType.DISABLE_ALL_HOOKS: "_disable_all_hooks",
             RequestType.TOGGLE_RECORDING: "_toggle_recording", RequestType.GET_TRANSITIONS: "_get_transitions"}
_TWO_PARTS = (RequestType.BLACKBOARD, RequestType.HOOK_INSERT, RequestType.HOOK_REMOVE, RequestType.BREAKPOINT_UNLOCK,
              RequestType.TOGGLE_RECORDING)
_PRE, _POST = 0, 1
_STATUSES = {SUCCESS: Status.SUCCESS, FAILURE: Status.FAILURE}


class Groot2Error(CosearchError, RuntimeError):
    """The publisher cannot start (a port in use, an address not of this machine)."""


def json_value(value: Any) -> Any:
    """A blackboard value as BT.CPP's JsonExporter presents it: strings, integers, doubles
    and lists of them as themselves, bools as 0 or 1, anything else (a frame, an
    observation) as null."""
    if isinstance(value, bool):
        return int(value)            # a bool in BT.CPP's Any is an integer
    if isinstance(value, (str, int, float)):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, (str, int, float)) and not isinstance(v, bool)
                                                for v in value):
        return list(value)
    return None


def blackboard_values(node: Behaviour) -> dict[str, Any]:
    """The entries of `node`'s own blackboard scope (not its parents'), by key, sorted as
    BT.CPP's JSON objects are."""
    scope = scope_of(node)
    prefix = scope.namespace
    out: dict[str, Any] = {}
    for key, value in py_trees.blackboard.Blackboard.storage.items():
        if key.startswith(prefix) and "/" not in key[len(prefix):]:
            out[key[len(prefix):].replace("%2E", ".")] = json_value(value)
    for key, value in scope.constants.items():
        out.setdefault(key, json_value(value))
    return dict(sorted(out.items(), key=lambda kv: kv[0].encode()))


class Groot2Publisher:
    """Serves `tree` (a GrootTree) and the statuses of `tracker` to Groot2."""

    def __init__(self, tree: GrootTree, tracker: StatusTracker, *, host: str = LOOPBACK, port: int = DEFAULT_PORT,
                 heartbeat_s: float = HEARTBEAT_S, seed: int | None = None,
                 pause: Callable[[Behaviour], None] | None = None, resume: Callable[[Behaviour], None] | None = None,
                 interrupted: Callable[[], bool] | None = None) -> None:
        self.tree = tree
        self.tracker = tracker
        self.host, self.port = host, port
        self.heartbeat_s = heartbeat_s
        self.uuid = tree_uuid(random.Random(seed))
        self.xml = tree.xml()
        self._pause, self._resume = pause, resume
        self._interrupted = interrupted or (lambda: False)
        self._hooks: tuple[dict[int, Hook], dict[int, Hook]] = ({}, {})   # by position: uid -> hook
        self._lock = threading.Condition()
        self._pub_lock = threading.Lock()
        self._recording = False
        self._record_start_us = 0
        self._transitions: deque[tuple[int, int, int]] = deque(maxlen=RECORDING_CAP)
        self._last_request = time.monotonic()
        self._heartbeat = True
        self._running = False
        self._thread: threading.Thread | None = None
        self._context: zmq.Context | None = None
        self._server: zmq.Socket | None = None
        self._publisher: zmq.Socket | None = None
        self._wrapped: list[tuple[Behaviour, Any]] = []
        self.breakpoints_reached = 0

    # Lifetime ----------------------------------------------------------------------------
    def start(self) -> "Groot2Publisher":
        """Bind both sockets (Groot2Error, one sentence, when that fails) and serve."""
        self._context = zmq.Context()
        try:
            self._server = self._bind(zmq.REP, self.port)
            self._publisher = self._bind(zmq.PUB, self.port + 1)
        except Groot2Error:
            self.close()
            raise
        self.tracker.listeners.append(self._record)
        for entry in self.tree.nodes:
            self._wrap(entry.node, entry.uid)
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="groot2", daemon=True)
        self._thread.start()
        return self

    def _bind(self, kind: int, port: int) -> zmq.Socket:
        assert self._context is not None
        socket = self._context.socket(kind)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.SNDTIMEO, 1000)
        try:
            socket.bind(f"tcp://{self.host}:{port}")
        except zmq.ZMQError as exc:
            socket.close()
            why = "it is in use" if exc.errno == zmq.EADDRINUSE else exc.strerror
            raise Groot2Error(f"--groot-port: cannot serve Groot2 on {self.host}:{port} ({why}); "
                              "give another --groot-port") from None
        return socket

    def close(self) -> None:
        """Release any held breakpoint, stop serving and close the sockets."""
        self._running = False
        with self._lock:
            for hooks in self._hooks:
                for hook in hooks.values():
                    hook.enabled = False
            self._lock.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        for node, previous in reversed(self._wrapped):
            if previous is None:
                node.__dict__.pop("tick", None)
            else:
                node.__dict__["tick"] = previous
        self._wrapped.clear()
        if self._record in self.tracker.listeners:
            self.tracker.listeners.remove(self._record)
        for socket in (self._server, self._publisher):
            if socket is not None:
                socket.close(linger=0)
        self._server = self._publisher = None
        if self._context is not None:
            self._context.term()
            self._context = None

    def __enter__(self) -> "Groot2Publisher":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # The server thread -------------------------------------------------------------------
    def _serve(self) -> None:
        assert self._server is not None
        poller = zmq.Poller()
        poller.register(self._server, zmq.POLLIN)
        while self._running:
            self._check_heartbeat()
            try:
                if not poller.poll(10):
                    continue
                frames = self._server.recv_multipart()
            except zmq.ZMQError:
                break
            self._last_request = time.monotonic()
            self._check_heartbeat()
            try:
                reply = self._answer(frames)
            except ProtocolError as exc:
                reply = [b"error", str(exc).encode()]
            try:
                self._server.send_multipart(reply)
            except zmq.ZMQError:
                break

    def _check_heartbeat(self) -> None:
        alive = time.monotonic() - self._last_request < self.heartbeat_s
        if alive != self._heartbeat:
            self._heartbeat = alive
            self._enable_all(alive)

    def _answer(self, frames: list[bytes]) -> list[bytes]:
        request = RequestHeader.unpack(frames[0])
        handler = _HANDLERS.get(request.type)
        if handler is None:
            raise ProtocolError("Request not recognized")
        if request.type in _TWO_PARTS and len(frames) != 2:
            raise ProtocolError("must be 2 parts message")
        return [reply_header(request, self.uuid), *getattr(self, handler)(frames)]

    # One method per request type (BT.CPP's Groot2Publisher::serverLoop); each returns the
    # reply's parts after its header.
    def _full_tree(self, frames: list[bytes]) -> list[bytes]:
        return [self.xml.encode("utf-8")]

    def _status(self, frames: list[bytes]) -> list[bytes]:
        return [self.tracker.status_buffer()]

    def _blackboard(self, frames: list[bytes]) -> list[bytes]:
        return [self._blackboards(frames[1].decode("utf-8", "replace"))]

    def _hook_insert(self, frames: list[bytes]) -> list[bytes]:
        data = parse_json(frames[1])
        for item in data if isinstance(data, list) else [data]:
            self._insert(Hook.from_json(item))
        return []

    def _breakpoint_unlock(self, frames: list[bytes]) -> list[bytes]:
        self._unlock(parse_json(frames[1]))
        return []

    def _hook_remove(self, frames: list[bytes]) -> list[bytes]:
        data = parse_json(frames[1])
        if not isinstance(data, dict) or not self._remove(data.get("position"), data.get("uid")):
            raise ProtocolError("Node ID not found")
        return []

    def _hooks_dump(self, frames: list[bytes]) -> list[bytes]:
        with self._lock:
            hooks = [h.to_json() for position in self._hooks for h in position.values()]
        return [json.dumps(hooks, separators=(",", ":"), sort_keys=True).encode()]

    def _remove_all_hooks(self, frames: list[bytes]) -> list[bytes]:
        with self._lock:
            for hooks in self._hooks:
                for hook in hooks.values():
                    hook.enabled = False
                hooks.clear()
            self._lock.notify_all()
        return []

    def _disable_all_hooks(self, frames: list[bytes]) -> list[bytes]:
        self._enable_all(False)
        return []

    def _toggle_recording(self, frames: list[bytes]) -> list[bytes]:
        command = frames[1].decode("utf-8", "replace")
        if command == "start":
            with self._lock:
                self._record_start_us = self.tracker.clock_us()
                self._transitions.clear()
                self._recording = True
            return [str(time.time_ns() // 1000).encode()]
        if command == "stop":
            self._recording = False
        return []

    def _get_transitions(self, frames: list[bytes]) -> list[bytes]:
        with self._lock:
            taken = list(self._transitions)
            self._transitions.clear()
        return [transitions_body(taken)]

    def _blackboards(self, names: str) -> bytes:
        """BLACKBOARD: each named subtree instance's own entries; "ROOT" added (the root
        blackboard) when a named one is not the root, as BT.CPP's dump does."""
        out: dict[str, Any] = {}
        root_scope = scope_of(self.tree.root)
        for name in names.split(";"):
            subtree = self.tree.subtree(name)
            if subtree is None:
                continue
            node = self.tree.scope_node(subtree)
            if scope_of(node) is not root_scope:
                if name == "ROOT":
                    raise ProtocolError("blackboard dump request uses reserved name [ROOT] together with an "
                                        "external root blackboard export")
                out.setdefault("ROOT", blackboard_values(self.tree.root) or None)
            out[name] = blackboard_values(node) or None       # an empty blackboard is null
        return msgpack.packb(dict(sorted(out.items(), key=lambda kv: kv[0].encode())), use_bin_type=True)

    # Hooks -------------------------------------------------------------------------------
    def _insert(self, hook: Hook) -> None:
        if self.tree.by_uid(hook.uid) is None:
            raise ProtocolError("Node ID not found")
        with self._lock:
            existing = self._hooks[hook.position].get(hook.uid)
            if existing is None:
                self._hooks[hook.position][hook.uid] = hook
                return
            was_breakpoint = existing.mode == _BREAKPOINT
            existing.update(hook)
            if was_breakpoint and existing.mode == _REPLACE:
                existing.ready = True
                self._lock.notify_all()

    def _unlock(self, data: Any) -> None:
        if not isinstance(data, dict):
            raise ProtocolError("an unlock is a JSON object")
        try:
            uid, position, remove = data["uid"], data["position"], data["remove_when_done"]
            wanted = data["desired_status"]
        except KeyError as exc:
            raise ProtocolError(f"an unlock needs the field {exc.args[0]!r}") from None
        # As BT.CPP's unlock: SUCCESS or FAILURE replaces the node's result; anything else runs it.
        status = STATUS_NAMES[wanted] if wanted in ("SUCCESS", "FAILURE") else SKIPPED
        with self._lock:
            hook = self._hooks[position].get(uid) if position in (_PRE, _POST) else None
            if hook is None or self.tree.by_uid(uid) is None:
                raise ProtocolError("Node ID not found")
            hook.desired_status = status
            hook.once = hook.once or bool(remove)
            if hook.mode == _BREAKPOINT:
                hook.ready = True
                self._lock.notify_all()

    def _remove(self, position: Any, uid: Any) -> bool:
        with self._lock:
            if position not in (_PRE, _POST) or uid not in self._hooks[position]:
                return False
            hook = self._hooks[position].pop(uid)
            hook.enabled = False
            self._lock.notify_all()
            return True

    def _enable_all(self, enable: bool) -> None:
        with self._lock:
            for hooks in self._hooks:
                for hook in hooks.values():
                    hook.enabled = enable
            self._lock.notify_all()

    def _wrap(self, node: Behaviour, uid: int) -> None:
        previous = node.__dict__.get("tick")
        inner = previous if previous is not None else type(node).tick.__get__(node)
        publisher = self

        def tick() -> Iterator[Behaviour]:
            pre = publisher._hooks[_PRE].get(uid)
            if pre is not None and publisher.tracker.status[uid] not in (SUCCESS, FAILURE):
                status = publisher._run(pre, node, uid)
                if status in _STATUSES:
                    publisher._substitute(node, status)
                    yield node
                    return
            if publisher._hooks[_POST].get(uid) is None:
                yield from inner()
                return
            last = None
            for item in inner():
                if last is not None:
                    yield last
                last = item
            post = publisher._hooks[_POST].get(uid)
            if post is not None:
                status = publisher._run(post, node, uid)
                if status in _STATUSES:
                    publisher._substitute(node, status)
            if last is not None:
                yield last

        node.__dict__["tick"] = tick
        self._wrapped.append((node, previous))

    @staticmethod
    def _substitute(node: Behaviour, status: int) -> None:
        if node.status == Status.RUNNING:
            node.stop(Status.INVALID)      # a replaced running node is halted first (BT.CPP leaves it be)
        node.status = _STATUSES[status]

    def _run(self, hook: Hook, node: Behaviour, uid: int) -> int:
        """Fire `hook` in the tick: the status the node should return (SKIPPED: run it)."""
        with self._lock:
            if not hook.enabled:
                return SKIPPED
        self._announce(uid)
        with self._lock:
            if hook.mode == _BREAKPOINT and hook.enabled and not hook.ready:
                self.breakpoints_reached += 1
                if self._pause is not None:
                    self._pause(node)
                try:
                    while not (hook.ready or not hook.enabled or not self._running or self._interrupted()):
                        self._lock.wait(0.05)
                finally:
                    if self._resume is not None:
                        self._resume(node)
            hook.ready = False
            if not hook.enabled or self._interrupted():
                return SKIPPED
            status = hook.desired_status
            if hook.once:
                hook.enabled = False
                if self._hooks[hook.position].get(hook.uid) is hook:
                    del self._hooks[hook.position][hook.uid]
            return status

    def _announce(self, uid: int) -> None:
        publisher = self._publisher
        if publisher is None:
            return
        header = RequestHeader(RequestType.BREAKPOINT_REACHED, random.getrandbits(32)).pack()
        with self._pub_lock:
            try:
                publisher.send_multipart([header, str(uid).encode()], flags=zmq.NOBLOCK)
            except zmq.ZMQError:
                pass

    # Recording ---------------------------------------------------------------------------
    def _record(self, t_us: int, uid: int, status: int) -> None:
        if self._recording:
            self._transitions.append((max(0, t_us - self._record_start_us), uid, status))
