"""Security of what cosearch reads: nothing in an input file is executed, imported or used
as a path to read or write; XML is parsed without DTDs or entities, YAML safe-loaded
only; a log's attachment names never become files; the live view listens on loopback
unless told otherwise, answers only the Foxglove app's origins and non-browser clients, and
a taken port stops `cosearch run --live` before anything is written. (The attacks on each format's parser are in
tests/test_bad_input_{xml,yaml,mcap}.py; this file is about what happens around them.)"""

from __future__ import annotations

import ast
import base64
import gc
import inspect
import json
import logging
import os
import shutil
import socket
import ssl
import time
from pathlib import Path

import pytest
import yaml

from logs import live, recorder
from mission import recording
from logs.reader import read_attachments
from tests.badinput import GOLDEN, ROOT, assert_one_sentence, rewrite_log, run_cli

PACKAGES = ("behaviours", "control", "perception", "robots", "logs", "mission")


@pytest.fixture(scope="module")
def attached() -> dict[str, bytes]:
    return read_attachments(GOLDEN)


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


# A log's attachments never become files -----------------------------------------------------
EVIL_NAMES = ["../../escaped.txt", "../escaped_too.txt", "..\\..\\windows.txt", "mission.xml/../../../up.txt",
              "./././x/../../../dots.txt", "", " ", "a\nb", "nul\x00name", "\x1b[2Jclear", "~/home.txt",
              "config.yaml\x00../../x"]


def test_attachment_names_never_become_files_outside_the_run_folder(tmp_path, monkeypatch, attached):
    absolute = tmp_path / "absolute" / "target.txt"
    names = [*EVIL_NAMES, str(absolute), "//" + str(absolute)]
    work = tmp_path / "a" / "b" / "work"
    work.mkdir(parents=True)
    log = rewrite_log(GOLDEN, work / "evil.mcap", max_ticks=40,
                      extra_attachments={name: b"written by an attachment" for name in names})
    monkeypatch.chdir(work)
    before = _files(tmp_path)
    out = work / "out"
    outcomes = [run_cli("log", "info", log), run_cli("log", "info", log, "--json"),
                run_cli("log", "info", log, "--verify"), run_cli("replay", log),
                run_cli("log", "export", log, "--video", out / "camera.mp4")]
    for outcome in outcomes:
        assert outcome.code == 0, outcome
    created = _files(tmp_path) - before
    assert created == {out / "camera.mp4"}, created
    assert not absolute.exists()
    for outcome in outcomes:
        assert "written by an attachment" not in outcome.out
    # the names are shown, escaped, not sent raw to the terminal
    text = outcomes[0].out
    assert "\x1b" not in text and "\x00" not in text and "\\x1b[2Jclear" in text
    assert set(json.loads(outcomes[1].out)["attachments"]) >= set(names)


def test_an_attached_tree_is_xml_text_never_a_path_to_read(tmp_path, attached):
    # A valid tree on disk; the log's mission.xml names it instead of holding XML.
    other = tmp_path / "other.xml"
    other.write_bytes(attached["mission.xml"])
    log = rewrite_log(GOLDEN, tmp_path / "pointing.mcap", max_ticks=20,
                      attachments={**attached, "mission.xml": str(other).encode()})
    line = assert_one_sentence(run_cli("replay", log), f"{log}:mission.xml: line 1", "malformed XML")
    assert str(other) not in line.split("mission.xml", 1)[1]


@pytest.mark.parametrize("content,mention", [
    (b"\xff\xfe<root/>", "malformed XML"),
    (b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><root>&x;</root>',
     "DTDs and entity declarations are not allowed"),
    (b'<root BTCPP_format="4"><BehaviorTree><Evil/></BehaviorTree></root>', "unknown node 'Evil'"),
])
def test_a_bad_attached_tree_is_one_sentence_naming_the_log(tmp_path, attached, content, mention):
    log = rewrite_log(GOLDEN, tmp_path / "bad_tree.mcap", max_ticks=20, attachments={**attached,
                                                                                      "mission.xml": content})
    assert_one_sentence(run_cli("replay", log), f"{log}:mission.xml: line ", mention)


def test_a_profile_path_named_in_a_log_is_not_read(tmp_path, attached):
    profile = tmp_path / "profile.yaml"
    profile.write_bytes(attached["profile.yaml"])          # a valid profile, but on this disk
    config = yaml.safe_load(attached["config.yaml"])
    config["profile"] = str(profile)
    files = {k: v for k, v in attached.items() if k != "profile.yaml"}
    files["config.yaml"] = yaml.safe_dump(config).encode()
    log = rewrite_log(GOLDEN, tmp_path / "no_profile.mcap", max_ticks=20, attachments=files)
    assert_one_sentence(run_cli("replay", log), log, "no profile.yaml attachment", "not a bundled one")


@pytest.mark.parametrize("name", ["config.yaml", "profile.yaml"])
def test_attached_yaml_is_safe_loaded_and_bounded(tmp_path, attached, name):
    marker = tmp_path / "pwned"
    evil = {
        "python": f"markers: !!python/object/apply:os.mkdir [{marker}]\n".encode(),
        "bomb": ("a0: &a0 [x, x, x, x, x, x, x, x, x]\n" + "".join(
            f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 9)) + "name: *a8\n").encode(),
        "duplicate": attached[name] + b"\nprofile: ardrone2\nprofile: tello\n",
    }
    for kind, content in evil.items():
        log = rewrite_log(GOLDEN, tmp_path / f"{kind}.mcap", max_ticks=5, attachments={**attached, name: content})
        line = assert_one_sentence(run_cli("replay", log), f"{log}:{name}: ")
        assert ("could not determine a constructor" in line) if kind == "python" else True, line
        assert ("anchors and aliases" in line) if kind == "bomb" else True, line
    assert not marker.exists()


def test_a_result_record_without_ticks_does_not_break_log_info(tmp_path):
    from logs.reader import read_metadata

    meta = read_metadata(GOLDEN)
    meta["cosearch.result"] = {"status": "\x1b[31msucceeded", "mission_time_s": "1.5"}
    log = rewrite_log(GOLDEN, tmp_path / "odd_result.mcap", max_ticks=5, metadata=meta)
    outcome = run_cli("log", "info", log)
    assert outcome.code == 0 and "1.5 s, None ticks" in outcome.out and "\x1b" not in outcome.out, outcome


# The live view listens on loopback ----------------------------------------------------------
def test_every_live_server_entry_point_defaults_to_loopback():
    assert inspect.signature(recorder.live_server).parameters["host"].default == "127.0.0.1"
    assert inspect.signature(recorder.McapRecorder.live_server).parameters["host"].default == "127.0.0.1"
    assert inspect.signature(recording.record_mission).parameters["live_host"].default == "127.0.0.1"


class _Stop(Exception):
    pass


def test_cosearch_run_live_binds_127_0_0_1(tmp_path, monkeypatch):
    """The real CLI path down to foxglove.start_server, which is replaced; every socket the
    live view listens on (the early port check, the Origin gate) is asked for on 127.0.0.1."""
    calls: list[dict] = []
    listens: list[tuple] = []
    create_server = socket.create_server

    def fake_start_server(**kwargs):
        calls.append(kwargs)
        raise _Stop()

    def recording_create_server(address, **kwargs):
        listens.append(address)
        return create_server(("127.0.0.1", 0), **kwargs)      # not the user's 8765: the test must not need it

    monkeypatch.setattr(live.foxglove, "start_server", fake_start_server)
    monkeypatch.setattr(live.socket, "create_server", recording_create_server)
    with pytest.raises(_Stop):
        run_cli("run", "forward_search", "--world", "centre", "--live", "--no-log", "--out", tmp_path / "run")
    assert len(calls) == 1 and calls[0]["host"] == "127.0.0.1", calls
    assert listens == [("127.0.0.1", 8765), ("127.0.0.1", 8765)], listens    # check_live_port, then the gate


def test_live_server_passes_an_explicit_host_through_to_the_gate_only(monkeypatch):
    calls: list[dict] = []
    listens: list[tuple] = []
    create_server = socket.create_server

    class Backend:
        port = 1
        stopped = False

        def stop(self):
            self.stopped = True

    monkeypatch.setattr(live.foxglove, "start_server", lambda **kw: calls.append(kw) or Backend())
    monkeypatch.setattr(live.socket, "create_server",
                        lambda address, **kw: listens.append(address) or create_server(("127.0.0.1", 0), **kw))
    server = recorder.live_server(port=0)
    server.stop()
    assert listens[-1] == ("127.0.0.1", 0) and calls[-1]["host"] == "127.0.0.1" and server.backend.stopped
    server = recorder.live_server("0.0.0.0", 0)                # only when asked
    server.stop()
    # The gate listens where asked; the SDK's own server stays on loopback whatever the host.
    assert listens[-1] == ("0.0.0.0", 0) and calls[-1]["host"] == "127.0.0.1" and calls[-1]["port"] == 0


# The live view answers the Foxglove app and non-browser clients, not other web pages ----------
def _upgrade(port: int, *origins: str, tls: ssl.SSLContext | None = None) -> bytes:
    """A WebSocket upgrade request (as the Foxglove app sends it, with `origins` as Origin
    headers) to 127.0.0.1:`port`; what came back within a few seconds: the HTTP answer and,
    on 101, the start of the stream (the SDK's serverInfo message)."""
    key = base64.b64encode(os.urandom(16)).decode()
    request = (f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n"
               + "".join(f"Origin: {origin}\r\n" for origin in origins) + "\r\n")
    with socket.create_connection(("127.0.0.1", port), timeout=5) as raw:
        sock = tls.wrap_socket(raw, server_hostname="127.0.0.1") if tls is not None else raw
        sock.sendall(request.encode())
        data = b""
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and b"serverInfo" not in data:
            try:
                chunk = sock.recv(65536)
            except (socket.timeout, ConnectionError):
                break
            if not chunk:
                break
            data += chunk
    return data


@pytest.fixture
def live_view():
    rec = recorder.McapRecorder(None)
    server = rec.live_server(port=0)
    yield server
    rec.close()


@pytest.mark.parametrize("origins", [["https://evil.example"], ["null"], ["http://127.0.0.1:8000"],
                                     ["https://app.foxglove.dev.evil.example"],
                                     ["https://app.foxglove.dev", "https://evil.example"]],
                         ids=["evil", "null", "local_page", "lookalike", "two_origins"])
def test_a_browser_page_of_another_origin_is_refused(live_view, origins, caplog):
    with caplog.at_level(logging.WARNING, logger="cosearch.live"):
        answer = _upgrade(live_view.port, *origins)
        again = _upgrade(live_view.port, *origins)
    assert answer.startswith(b"HTTP/1.1 403 Forbidden\r\n"), answer
    assert again.startswith(b"HTTP/1.1 403 "), again
    assert b"serverInfo" not in answer + again and b"101" not in answer.split(b"\r\n")[0]
    named = [r for r in caplog.records if "refused a connection" in r.getMessage()]
    assert len(named) <= 1, "a refused origin is named once, not once per attempt"
    if len(origins) == 1:
        assert len(named) == 1 and repr(origins[0]) in named[0].getMessage() and live.ORIGINS_ENV in named[0].getMessage()


@pytest.mark.parametrize("origins", [[], ["https://app.foxglove.dev"], ["https://APP.foxglove.dev/"], ["file://"]],
                         ids=["no_origin", "foxglove_web", "foxglove_web_spelt_otherwise", "foxglove_desktop"])
def test_non_browser_clients_and_the_foxglove_app_connect_and_get_the_stream(live_view, origins):
    answer = _upgrade(live_view.port, *origins)
    assert answer.startswith(b"HTTP/1.1 101 Switching Protocols\r\n"), answer
    assert b'"op":"serverInfo","name":"cosearch"' in answer, answer


def test_more_origins_are_allowed_by_the_environment_variable_or_the_option(monkeypatch):
    monkeypatch.setenv(live.ORIGINS_ENV, "http://localhost:8080, null")
    rec = recorder.McapRecorder(None)
    try:
        server = rec.live_server(port=0)
        assert _upgrade(server.port, "http://localhost:8080").startswith(b"HTTP/1.1 101 ")
        assert _upgrade(server.port, "null").startswith(b"HTTP/1.1 101 ")
        assert _upgrade(server.port, "https://evil.example").startswith(b"HTTP/1.1 403 ")
    finally:
        rec.close()
    monkeypatch.delenv(live.ORIGINS_ENV)
    server = live.live_server(port=0, origins=["https://my.example"])
    try:
        assert _upgrade(server.port, "https://my.example").startswith(b"HTTP/1.1 101 ")
        assert _upgrade(server.port, "null").startswith(b"HTTP/1.1 403 ")
    finally:
        server.stop()


@pytest.mark.skipif(shutil.which("openssl") is None, reason="the inner port has TLS only where openssl is")
def test_the_sdk_servers_own_port_is_no_back_door_for_a_web_page(live_view):
    """A page that finds the inner port by scanning can only try ws:// (refused: it is TLS)
    or wss:// (its browser refuses this run's self-signed certificate)."""
    inner = live_view.backend.port
    assert inner != live_view.port
    assert b"101" not in _upgrade(inner, "https://evil.example")[:40]
    with pytest.raises(ssl.SSLCertVerificationError):
        _upgrade(inner, "https://evil.example", tls=ssl.create_default_context())


def test_without_openssl_the_live_view_still_works_and_says_its_inner_port_is_plain(monkeypatch):
    monkeypatch.setattr(live, "_self_signed_certificate", lambda: None)
    with pytest.warns(RuntimeWarning, match="inner WebSocket port has no TLS"):
        server = live.live_server(port=0)
    try:
        assert _upgrade(server.port).startswith(b"HTTP/1.1 101 ")
        assert _upgrade(server.port, "https://evil.example").startswith(b"HTTP/1.1 403 ")
    finally:
        server.stop()


def test_check_live_port_refuses_a_taken_port_in_one_sentence():
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        with pytest.raises(live.LiveViewError) as caught:
            recorder.check_live_port("127.0.0.1", port)
        with pytest.raises(live.LiveViewError):
            recorder.live_server("127.0.0.1", port)          # the server itself says the same
    message = str(caught.value)
    assert message.startswith(f"127.0.0.1:{port} is already in use") and "\n" not in message, message
    recorder.check_live_port("127.0.0.1", port)               # free again: no error


def test_cosearch_run_live_with_the_port_taken_is_one_sentence_and_leaves_no_log(tmp_path, monkeypatch):
    # The CLI's port is 8765, which a parallel test run may hold and free at any moment; the
    # check is pointed at a port this test holds throughout (the binding itself is real).
    # Sockets an earlier test in this worker left unclosed are finalised now, not during the
    # CLI call, whose ResourceWarnings would be its stderr (seen once in a clean-clone run).
    gc.collect()
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        monkeypatch.setattr(live.check_live_port, "__defaults__", ("127.0.0.1", port))
        outcome = run_cli("run", "forward_search", "--world", "centre", "--live", "--out", tmp_path / "run")
    assert_one_sentence(outcome, "--live", f"127.0.0.1:{port}", "already in use")
    assert not (tmp_path / "run").exists(), "a run folder (or log) was left behind"


# Nothing from an input file is executed or imported -------------------------------------------
FORBIDDEN_CALLS = {"eval", "exec", "__import__", "import_module", "execfile", "run_path", "run_module",
                   "unsafe_load", "full_load", "load_all", "unsafe_load_all", "full_load_all"}
FORBIDDEN_BUILTINS = {"compile"}     # as a bare name: re.compile is fine
# The one import by name: a --drone URL's backend, looked up in a fixed table (the scheme is
# checked against it first), never a string from a file.
ALLOWED = {("mission/hardware.py", "import_module")}
FORBIDDEN_MODULES = {"pickle", "cPickle", "marshal", "shelve", "dill", "runpy", "xml.dom", "xml.dom.minidom",
                     "xml.sax", "lxml", "lxml.etree", "xml.etree.cElementTree"}


def _sources() -> list[Path]:
    return sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def test_no_source_file_evaluates_or_imports_what_it_reads():
    problems = []
    for path in _sources():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.Call):
                name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
                bare = isinstance(node.func, ast.Name)
                if (name in FORBIDDEN_CALLS or bare and name in FORBIDDEN_BUILTINS) and \
                        (str(path.relative_to(ROOT)), name) not in ALLOWED:
                    problems.append(f"{where}: calls {name}()")
                if name == "load" and isinstance(node.func, ast.Attribute) and \
                        getattr(node.func.value, "id", "") == "yaml":
                    loader = next((k.value for k in node.keywords if k.arg == "Loader"), None)
                    if not (isinstance(loader, ast.Name) and loader.id == "_SafeLoader" and path.name == "schema.py"):
                        problems.append(f"{where}: yaml.load without the safe loader")
                if name in ("fromstring", "parse", "XML", "iterparse") and isinstance(node.func, ast.Attribute) \
                        and getattr(node.func.value, "id", "") in ("ET", "ElementTree", "etree"):
                    problems.append(f"{where}: parses XML with the standard library (use defusedxml)")
                if any(k.arg == "shell" and isinstance(k.value, ast.Constant) and k.value.value for k in node.keywords):
                    problems.append(f"{where}: runs a shell")
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                modules = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for module in modules:
                    if module in FORBIDDEN_MODULES and not (module == "xml.sax" and isinstance(node, ast.ImportFrom)):
                        problems.append(f"{where}: imports {module}")
                if isinstance(node, ast.ImportFrom) and node.module == "xml.etree.ElementTree":
                    if any(a.name not in ("ParseError",) for a in node.names):
                        problems.append(f"{where}: imports the standard XML parser")
    assert not problems, "\n".join(problems)


def test_the_one_import_by_name_is_from_a_fixed_table():
    from mission.hardware import DRONE_SCHEMES, open_drone
    from robots.clock import WallClock

    assert all(module.startswith("robots.") for module, _, _ in DRONE_SCHEMES.values())
    with pytest.raises(ValueError, match="expected tello://HOST or ardrone2://HOST"):
        open_drone("os.system://x", WallClock())


def test_yaml_goes_through_a_safe_loader():
    from robots import schema

    assert issubclass(schema._SafeLoader, yaml.SafeLoader)
    # the constructors a SafeLoader has are the plain-data ones
    tags = set(schema._SafeLoader.yaml_constructors)
    assert not any("python" in str(tag) for tag in tags), tags
    assert not any("python" in str(tag) for tag in schema._SafeLoader.yaml_multi_constructors)


def test_the_xml_parser_forbids_dtds_entities_and_external_references():
    from mission.xml import parse as tree_xml

    source = inspect.getsource(tree_xml.parse_xml)
    assert "DefusedXMLParser" in source
    for flag in ("forbid_dtd=True", "forbid_entities=True", "forbid_external=True"):
        assert flag in source, flag
