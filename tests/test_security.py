"""Security of what cosearch reads: nothing in an input file is executed, imported or used
as a path to read or write; XML is parsed without DTDs or entities, YAML safe-loaded
only; a log's attachment names never become files; the live view listens on loopback
unless told otherwise. (The attacks on each format's parser are in
tests/test_bad_input_{xml,yaml,mcap}.py; this file is about what happens around them.)"""

from __future__ import annotations

import ast
import inspect
import json
from pathlib import Path

import pytest
import yaml

from logs import recorder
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
    """The real CLI path down to foxglove.start_server, which is replaced: no socket opens."""
    calls: list[dict] = []

    def fake_start_server(**kwargs):
        calls.append(kwargs)
        raise _Stop()

    monkeypatch.setattr(recorder.foxglove, "start_server", fake_start_server)
    with pytest.raises(_Stop):
        run_cli("run", "forward_search", "--world", "centre", "--live", "--no-log", "--out", tmp_path / "run")
    assert len(calls) == 1 and calls[0]["host"] == "127.0.0.1", calls


def test_live_server_passes_an_explicit_host_through(monkeypatch):
    calls: list[dict] = []
    monkeypatch.setattr(recorder.foxglove, "start_server", lambda **kw: calls.append(kw) or "server")
    assert recorder.live_server() == "server" and calls[-1]["host"] == "127.0.0.1"
    recorder.live_server("0.0.0.0", 0)                     # only when asked
    assert calls[-1]["host"] == "0.0.0.0" and calls[-1]["port"] == 0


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
    from mission import xml as tree_xml

    source = inspect.getsource(tree_xml._parse_xml)
    assert "DefusedXMLParser" in source
    for flag in ("forbid_dtd=True", "forbid_entities=True", "forbid_external=True"):
        assert flag in source, flag
