"""Groot2 against BehaviorTree.CPP 4.10 itself: the tree XML with its UIDs and paths, the
status buffers over ticks, the .btlog and every request of the protocol, compared with the
bytes BT.CPP wrote (tests/btcpp/groot2, made by tests/btcpp/groot2check.cpp); then the
publisher driven by a pyzmq client through whole missions: statuses that change, the
blackboard, a breakpoint that holds a simulated mission (and a real drone, on the Tello
emulator, in a hover) until Groot2 releases it, and a replace hook whose node fails so
that the tree's fallback takes over."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import msgpack
import pytest
import zmq

from behaviours.base import reset_blackboard
from logs.btlog import MAGIC, BtlogWriter, read_btlog
from mission.bt import tick_once
from mission.cli import main
from mission.groot2.publisher import Groot2Publisher
from mission.groot2.status import StatusTracker
from mission.groot2.tree import GrootTree
from mission.missions import mission_registry, sim_mission
from mission.registry import default_registry
from mission.xml import load_tree

REFERENCE = Path(__file__).parent / "btcpp" / "groot2"
PARITY = Path(__file__).parent / "btcpp"


def _tree_file(reference: Path) -> Path:
    name = reference.name.split(".")[0]
    return PARITY / f"{name}.xml" if reference.parent.name == "parity" else reference.parent / f"{name}.xml"


def _loaded(xml: Path, registry=None):
    if registry is None:      # the parity trees' enums (btcheck's LEFT=1 RIGHT=2)
        registry = default_registry()
        registry.register_enums({"LEFT": 1, "RIGHT": 2})
    reset_blackboard()
    root = load_tree(xml, registry)
    root.setup(now_ns=lambda: 0)
    return root, registry


def _canonical(element: ET.Element, subset: bool = False):
    return element.tag, frozenset(element.attrib.items()), tuple(_canonical(c, subset) for c in element)


def _same(want, got, subset: bool, where: str = "") -> None:
    tag, attrs, children = want
    assert tag == got[0], where
    assert (attrs <= got[1]) if subset else (attrs == got[1]), f"{where}/{tag}: {sorted(attrs)} != {sorted(got[1])}"
    assert len(children) == len(got[2]), f"{where}/{tag}: children"
    for a, b in zip(children, got[2]):
        _same(a, b, subset, f"{where}/{tag}")


def _models(root: ET.Element) -> dict[str, tuple]:
    return {m.get("ID"): (m.tag, frozenset((p.tag, p.get("name")) for p in m if p.tag.endswith("_port")))
            for m in root.find("TreeNodesModel")}


FULLTREES = sorted(REFERENCE.glob("**/*.fulltree.xml"))
STATUSES = sorted(p for p in REFERENCE.glob("**/*.status.txt") if not p.name.startswith("mission_"))


@pytest.mark.parametrize("reference", FULLTREES, ids=lambda p: p.name.split(".")[0])
def test_the_tree_groot2_receives_is_the_one_bt_cpp_sends(reference):
    """Every node's UID, name, _fullpath and ports, one BehaviorTree per subtree instance,
    as BT.CPP's WriteTreeToXML writes them (attribute order aside: BT.CPP's is a hash
    map's). The mission trees ran in BT.CPP with stand-in leaves that know only the ports
    the tree sets, so there cosearch may add its defaults."""
    mission = reference.name.startswith("mission_")
    root, registry = _loaded(_tree_file(reference), mission_registry() if mission else None)
    _same_document(reference.read_text(), GrootTree(root, registry).xml(), subset=mission)


def _same_document(want_text: str, got_text: str, subset: bool = False) -> None:
    """The same BehaviorTree elements (attribute order aside) and the same node models
    (IDs, kinds, port names and directions; the descriptions are each project's own)."""
    want, got = ET.fromstring(want_text), ET.fromstring(got_text)
    assert len(got.findall("BehaviorTree")) == len(want.findall("BehaviorTree"))
    for w, g in zip(want.findall("BehaviorTree"), got.findall("BehaviorTree")):
        _same(_canonical(w), _canonical(g), subset=subset)
    models_want, models_got = _models(want), _models(got)
    if subset:
        assert set(models_want) <= set(models_got)
    else:
        assert models_want == models_got


@pytest.mark.parametrize("reference", STATUSES, ids=lambda p: p.name.split(".")[0])
def test_the_status_buffer_over_every_tick_is_bt_cpps(reference):
    """The STATUS body before the first tick and after each (IDLE_FROM_* included), byte
    for byte, for the parity trees and the subtree tree."""
    want = [line for line in reference.read_text().splitlines() if line and not line.startswith("#")]
    root, registry = _loaded(_tree_file(reference))
    tracker = StatusTracker(GrootTree(root, registry), lambda: 0)
    tracker.attach()
    got = [f"0 {tracker.status_buffer().hex()}"]
    for tick in range(1, 15):
        status = tick_once(root, tracker.ended)
        got.append(f"{tick} {tracker.status_buffer().hex()}")
        if status.name in ("SUCCESS", "FAILURE"):
            break
    assert got == want


def test_the_btlog_has_bt_cpps_layout_and_transitions(tmp_path):
    """FileLogger2's header, and the (uid, status) of every transition, IDLE ones
    included, in BT.CPP's order, for the tree with subtrees; the file BT.CPP wrote reads."""
    reference = read_btlog(REFERENCE / "subtrees.btlog")
    root, registry = _loaded(REFERENCE / "subtrees.xml")
    tree = GrootTree(root, registry)
    tracker = StatusTracker(tree, lambda: 0)
    tracker.attach()
    path = tmp_path / "tree.btlog"
    with BtlogWriter(path, tree.xml(), 1_700_000_000_000_000) as writer:
        tracker.listeners.append(lambda t, uid, status: writer.add(t, uid, status))
        while tick_once(root, tracker.ended).name not in ("SUCCESS", "FAILURE"):
            pass
    data = path.read_bytes()
    size = struct.unpack_from("<i", data, len(MAGIC) + 1)[0]
    assert data[:len(MAGIC) + 1] == MAGIC + b"\x01" and data[len(MAGIC) + 5:len(MAGIC) + 5 + size] == tree.xml().encode()
    ours = read_btlog(path)
    assert ours.first_timestamp_us == 1_700_000_000_000_000
    assert [t[1:] for t in ours.transitions] == [t[1:] for t in reference.transitions]
    _same_document(reference.xml, ours.xml)


# A Groot2 client -------------------------------------------------------------------------
class Client:
    """Groot2's side: REQ to the publisher's port, SUB to the next."""

    def __init__(self, port: int) -> None:
        self.context = zmq.Context()
        self.req = self.context.socket(zmq.REQ)
        self.req.setsockopt(zmq.RCVTIMEO, 5000)
        self.req.setsockopt(zmq.LINGER, 0)
        self.req.connect(f"tcp://127.0.0.1:{port}")
        self.sub = self.context.socket(zmq.SUB)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"")
        self.sub.setsockopt(zmq.LINGER, 0)
        self.sub.connect(f"tcp://127.0.0.1:{port + 1}")
        self.next_id = 0x12345600

    def ask(self, letter: str, body: bytes | None = None) -> list[bytes]:
        self.next_id += 1
        header = struct.pack("<BBI", 2, ord(letter), self.next_id)
        self.req.send_multipart([header] + ([body] if body is not None else []))
        reply = self.req.recv_multipart()
        if reply[0] != b"error":
            assert reply[0][:6] == header and len(reply[0]) == 22, reply[0].hex()
        return reply

    def published(self, timeout_s: float = 5.0) -> list[bytes]:
        if self.sub.poll(int(timeout_s * 1000)):
            return self.sub.recv_multipart()
        raise AssertionError("no breakpoint notice was published")

    def close(self) -> None:
        self.req.close()
        self.sub.close()
        self.context.term()


def free_port() -> int:
    """A TCP port free on loopback, with the next one free too (Groot2 needs both)."""
    for _ in range(50):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        if port < 65535:
            with socket.socket() as second:
                try:
                    second.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
            return port
    raise RuntimeError("no two consecutive free ports")


def test_every_request_is_answered_as_bt_cpp_answers_it():
    """The fallback_hook run of groot2check: tree, status, a replace hook on `first_try`
    (dumped, fired, announced), the recorded transitions, the blackboard, the hook removed,
    and the three refusals, compared with what BT.CPP replied."""
    root, registry = _loaded(REFERENCE / "fallback_hook.xml")
    tree = GrootTree(root, registry)
    tracker = StatusTracker(tree, lambda: clock[0])
    tracker.attach()
    clock = [0]
    port = free_port()
    statuses = (REFERENCE / "fallback_hook.status.txt").read_text().split()
    hooked = (REFERENCE / "fallback_hook.status_hooked.txt").read_text().split()
    with Groot2Publisher(tree, tracker, port=port, seed=1) as publisher:
        client = Client(port)
        try:
            head, body = client.ask("T")
            assert head[6 + 6] >> 4 == 4 and head[6 + 8] >> 6 == 0b10     # UUID version 4, variant 10
            _same_document((REFERENCE / "fallback_hook.fulltree.xml").read_text(), body.decode())
            assert client.ask("S")[1].hex() == statuses[1]
            tick_once(root, tracker.ended)
            assert client.ask("S")[1].hex() == statuses[3]
            assert client.ask("B", b"MainTree")[1] and msgpack.unpackb(client.ask("B", b"MainTree")[1]) == \
                json.loads((REFERENCE / "fallback_hook.blackboard.json").read_text())
            insert = (REFERENCE / "fallback_hook.hook_insert.json").read_bytes().strip()
            assert len(client.ask("I", insert)) == 1
            assert client.ask("D")[1] == (REFERENCE / "fallback_hook.hooks_dump.json").read_bytes().strip()
            started = client.ask("r", b"start")[1]
            assert abs(int(started) - time.time_ns() // 1000) < 10_000_000
            clock[0] = 7
            tick_once(root, tracker.ended)
            assert client.ask("S")[1].hex() == hooked[3]
            notice = client.published()
            assert notice[0][:2] == b"\x02N" and len(notice[0]) == 6 and notice[1] == b"5"
            transitions = client.ask("t")[1]
            assert len(transitions) % 9 == 0
            got = [(int.from_bytes(transitions[i:i + 6], "little"), *struct.unpack_from("<HB", transitions, i + 6))
                   for i in range(0, len(transitions), 9)]
            want = [tuple(map(int, line.split()[:2]))
                    for line in (REFERENCE / "fallback_hook.transitions.txt").read_text().splitlines()]
            assert [t[1:] for t in got] == want and {t[0] for t in got} == {7}
            assert msgpack.unpackb(client.ask("B", b"MainTree")[1]) == \
                json.loads((REFERENCE / "fallback_hook.blackboard_hooked.json").read_text())
            assert len(client.ask("r", b"stop")) == 1
            assert len(client.ask("R", b'{"uid":5,"position":0}')) == 1
            assert client.ask("D")[1] == b"[]"
            refusals = {line.split()[0]: line.split(maxsplit=4)[4]
                        for line in (REFERENCE / "requests.txt").read_text().splitlines() if "6572726f72" in line}
            assert client.ask("R", b'{"uid":5,"position":0}') == [b"error", refusals["R_missing"].encode()]
            assert client.ask("Z") == [b"error", refusals["Z_unknown"].encode()]
            client.req.send_multipart([b"\x02S\x11\x56\x34"])
            assert client.req.recv_multipart() == [b"error", refusals["short_header"].encode()]
            assert publisher.breakpoints_reached == 0
        finally:
            client.close()


# Whole missions --------------------------------------------------------------------------
def _uid_of(xml: str, name: str) -> int:
    """The _uid Groot2 reads for the node called `name` (the first one)."""
    return int(next(e for e in ET.fromstring(xml).iter() if e.get("name") == name).get("_uid"))


def _hook(uid: int, mode: int, status: str = "SKIPPED", once: bool = False) -> bytes:
    return json.dumps({"enabled": True, "uid": uid, "mode": mode, "once": once, "desired_status": status,
                       "position": 0}).encode()


def _served(mission, **options):
    runner = mission.runner
    port = free_port()
    runner.groot_view(mission.registry).publish(port=port, pause=runner.hold_at_breakpoint,
                                                resume=runner.release_breakpoint,
                                                interrupted=runner.breakpoint_over, **options)
    return Client(port)


def _in_thread(mission) -> tuple[threading.Thread, list]:
    box: list = []
    thread = threading.Thread(target=lambda: box.append(mission.run()), daemon=True)
    thread.start()
    return thread, box


def test_a_breakpoint_holds_a_simulated_mission_and_the_world_until_groot2_releases_it():
    mission = sim_mission("forward_return_land", "paper")
    client = _served(mission)
    try:
        head, xml = client.ask("T")
        leg = _uid_of(xml.decode(), "ForwardLeg")
        assert client.ask("I", _hook(leg, mode=0))[0][:2] == b"\x02I"
        thread, box = _in_thread(mission)
        assert client.published(30.0)[1] == str(leg).encode()
        held_at = mission.runner.backend.now_ns()
        before = client.ask("S")[1]
        for _ in range(6):                     # 3 s held: past the 2 s tick watchdog, heartbeats sent
            time.sleep(0.5)
            assert client.ask("S")[1] == before
        assert mission.runner.backend.now_ns() == held_at      # simulated time waits with the tick
        unlock = {"uid": leg, "position": 0, "desired_status": "IDLE", "remove_when_done": True}
        assert len(client.ask("U", json.dumps(unlock).encode())) == 1
        thread.join(120)
        assert client.ask("D")[1] == b"[]"      # removed when done
    finally:
        client.close()
        mission.runner.groot.close()
    result = box[0]
    assert result.status == "succeeded", result.reason
    texts = [e["text"] for e in result.events if e["node"] == "groot2"]
    assert texts[0] == "breakpoint at ForwardLeg: the tree waits, the simulated world waits"
    assert texts[1].startswith("breakpoint at ForwardLeg released after ") and float(texts[1].split()[-2]) >= 3.0


def test_a_replaced_node_fails_without_running_and_the_trees_fallback_takes_over():
    """ReverseTrajectory replaced by FAILURE: it never runs, `FindHome` falls back to the
    square search for home, and the mission still lands on the CoBot."""
    mission = sim_mission("forward_return_land", "paper")
    client = _served(mission)
    seen: dict[int, set[int]] = {}
    try:
        xml = client.ask("T")[1].decode()
        reverse, square = _uid_of(xml, "ReverseTrajectory"), _uid_of(xml, "LookForHome")
        client.ask("I", _hook(reverse, mode=1, status="FAILURE"))
        mission.runner.groot.tracker.listeners.append(lambda t, uid, status: seen.setdefault(uid, set()).add(status))
        thread, box = _in_thread(mission)
        deadline = time.monotonic() + 180
        while thread.is_alive() and time.monotonic() < deadline:
            client.ask("S")                # Groot2's heartbeat: without it the hooks stand down after 5 s
            thread.join(0.5)
    finally:
        client.close()
        mission.runner.groot.close()
    result = box[0]
    assert result.status == "succeeded" and result.landed_on_cobot, result.reason
    assert seen[reverse] <= {0, 3} and 3 in seen[reverse]      # FAILURE straight from IDLE, never RUNNING
    assert 1 in seen[square]                                    # the fallback's square search ran


def test_groot2_going_silent_releases_a_breakpoint_and_its_return_restores_the_hooks():
    """As BT.CPP: no request for the heartbeat period disables every hook (a held tick
    goes on), and the next request enables them again."""
    root, registry = _loaded(REFERENCE / "fallback_hook.xml")
    tree = GrootTree(root, registry)
    tracker = StatusTracker(tree, lambda: 0)
    tracker.attach()
    port = free_port()
    with Groot2Publisher(tree, tracker, port=port, heartbeat_s=0.5):
        client = Client(port)
        try:
            client.ask("I", _hook(_uid_of(client.ask("T")[1].decode(), "first_try"), mode=0))
            ticked = threading.Thread(target=tick_once, args=(root, tracker.ended), daemon=True)
            started = time.monotonic()
            ticked.start()
            client.published()
            ticked.join(10)
            assert not ticked.is_alive() and 0.4 < time.monotonic() - started < 5
            assert root.status.name == "SUCCESS"              # released: the node ran
            assert json.loads(client.ask("D")[1])[0]["enabled"] is True
        finally:
            client.close()


def test_a_taken_groot2_port_is_refused_before_flight_in_one_sentence(tmp_path, capsys):
    port = free_port()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen()
        out = tmp_path / "run"
        assert main(["run", "forward_return_land", "--groot", "--groot-port", str(port), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"cosearch run: --groot-port: cannot serve Groot2 on 127.0.0.1:{port} (it is in use); "
                   "give another --groot-port")
    assert not out.exists()
    assert main(["run", "forward_return_land", "--groot-port", "1", "--out", str(out)]) == 2
    assert "--groot-port serves Groot2: add --groot" in capsys.readouterr().err


def test_every_run_writes_a_btlog_beside_its_log_and_export_rebuilds_it_from_the_mcap(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "forward_return_land", "--world", "paper", "--out", str(out)]) == 0
    live = read_btlog(out / "mission.btlog")
    assert live.transitions and live.transitions[-1][1:] == (1, 0)     # the root reset after it finished
    assert live.first_timestamp_us % 1_000_000 == 0 and live.first_timestamp_us > 1_700_000_000_000_000
    exported = tmp_path / "again.btlog"
    assert main(["log", "export", str(out / "mission.mcap"), "--btlog", str(exported)]) == 0
    assert exported.read_bytes() == (out / "mission.btlog").read_bytes()
    assert main(["log", "export", str(out / "mission.mcap"), "--btlog", str(exported)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_a_breakpoint_on_a_real_drone_holds_the_tree_while_the_supervisor_hovers_it(tello_emulator):
    """On the Tello emulator: the tree waits at ForwardLeg, the supervisor's watch sends a
    hover (the drone stays up), and after Groot2 releases it the flight goes on to land."""
    from mission.missions import hardware_mission
    from robots.interfaces import FlightState
    from tests.test_supervisor_hardware import url_of

    emulator = tello_emulator
    mission = hardware_mission("forward_search", url_of(emulator))
    client = _served(mission)
    try:
        leg = _uid_of(client.ask("T")[1].decode(), "ForwardLeg")
        client.ask("I", _hook(leg, mode=0))
        thread, box = _in_thread(mission)
        assert client.published(30.0)[1] == str(leg).encode()
        held = time.monotonic()
        for _ in range(4):
            time.sleep(0.5)
            client.ask("S")
        state = emulator.physics.wait_until(lambda s: True, 1.0)
        assert state is not None and state.state == FlightState.FLYING
        hovers = [c for c in emulator.physics.commands if c.kind == "move" and c.wall_ns * 1e-9 >= held
                  and (c.raw.decode() if isinstance(c.raw, bytes) else str(c.raw)).split() == ["rc", "0", "0", "0", "0"]]
        assert hovers, "no hover reached the drone while the breakpoint held"
        client.ask("U", json.dumps({"uid": leg, "position": 0, "desired_status": "IDLE",
                                    "remove_when_done": True}).encode())
        thread.join(120)
    finally:
        client.close()
        mission.runner.groot.close()
    result = box[0]
    assert result.landed, result.reason
    texts = [e["text"] for e in result.events if e["node"] in ("groot2", "supervisor")]
    assert "breakpoint at ForwardLeg: the tree waits, the drone hovers" in texts
    assert any(t.startswith("watchdog: no command for") for t in texts), texts
