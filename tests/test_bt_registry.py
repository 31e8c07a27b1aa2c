"""The node registry and the `cosearch tree` commands."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import pytest
from py_trees.common import Status

from behaviours.base import Leaf, Port
from mission.registry import NodeRegistry, default_registry
from mission.cli import build_parser
from mission.cli.common import UsageError
from mission.cli.tree import run_tree_command
from tests.test_bt_support import Move, registry


def test_default_registry_has_the_bt_cpp_builtins_and_is_fresh_each_time() -> None:
    reg = default_registry()
    for name in ("Sequence", "ReactiveSequence", "SequenceWithMemory", "Fallback", "ReactiveFallback", "Parallel",
                 "Inverter", "ForceSuccess", "ForceFailure", "RetryUntilSuccessful", "Repeat", "Timeout", "Delay",
                 "KeepRunningUntilFailure", "RunOnce", "AlwaysSuccess", "AlwaysFailure", "SetBlackboard"):
        assert name in reg and reg.get(name).builtin
    reg.register(Move)
    assert "Move" not in default_registry()


def test_specs_know_kind_ports_and_children() -> None:
    reg = registry()
    assert (reg.get("Sequence").kind, reg.get("Sequence").children) == ("Control", ">=1")
    assert (reg.get("Repeat").kind, reg.get("Repeat").children) == ("Decorator", "1")
    assert (reg.get("IsClear").kind, reg.get("IsClear").children) == ("Condition", "0")
    parallel = reg.get("Parallel")
    assert [(p.name, p.type, p.default) for p in parallel.ports] == [("success_count", int, -1),
                                                                     ("failure_count", int, 1)]
    assert reg.get("Move").description == "Test action with one port of each type."
    assert reg.get("Sequence").accepts(3) and not reg.get("Sequence").accepts(0)


def test_register_forms_and_mistakes() -> None:
    reg = NodeRegistry()

    @reg.leaf
    class Hover(Leaf):
        """Hold position."""
        PORTS = (Port("duration", float, 1.0),)

        def update(self) -> Status:
            return Status.SUCCESS

    @reg.leaf(name="Wait")
    class Pause(Leaf):
        def update(self) -> Status:
            return Status.SUCCESS

    assert reg.names() == ["Hover", "Wait"]
    assert reg.id_of(Pause()) == "Wait" and reg.id_of(Hover()) == "Hover"
    with pytest.raises(ValueError, match="already registered"):
        reg.register(Hover)
    with pytest.raises(TypeError):
        reg.register(int)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reserved"):
        reg.register(Pause, name="BehaviorTree")

    class Wrong(Leaf):
        KIND = "Control"
    with pytest.raises(ValueError, match="Action or Condition"):
        reg.register(Wrong)


# --- CLI ------------------------------------------------------------------------------

def parse(argv: list[str]) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = run_tree_command(parse(argv), registry(), out, err)
    return code, out.getvalue(), err.getvalue()


GOOD = """<root BTCPP_format="4">
  <BehaviorTree ID="Main">
    <Sequence>
      <Move distance="1"/>
      <SubTree ID="Check" obstacle="{obstacle}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Check"><IsClear/></BehaviorTree>
</root>
"""


@pytest.fixture
def good(tmp_path: Path) -> Path:
    path = tmp_path / "good.xml"
    path.write_text(GOOD.replace('<root BTCPP_format="4">', '<root BTCPP_format="4" main_tree_to_execute="Main">'))
    return path


def test_validate_ok(good: Path) -> None:
    code, out, err = run(["tree", "validate", str(good)])
    assert code == 0 and err == ""
    assert out == f"{good}: OK, tree 'Main', 4 nodes, 2 BehaviorTrees\n"


def test_validate_bad_file_is_one_sentence_and_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "bad.xml"
    path.write_text(GOOD.replace('distance="1"', 'distance="one"'))
    code, out, err = run(["tree", "validate", str(path)])
    assert code == 2 and out == ""
    assert err == f"cosearch: {path}: line 4: Move: port 'distance' expects a number, got 'one'\n"
    code, _, err = run(["tree", "validate", str(tmp_path / "nope.xml")])
    assert code == 2 and "cannot read" in err and err.count("\n") == 1


def test_show_export_and_nodes(good: Path, tmp_path: Path) -> None:
    code, out, _ = run(["tree", "show", str(good)])
    assert code == 0 and "├── Move  distance=1" in out and "└── IsClear" in out
    code, out, _ = run(["tree", "export", str(good), "--xml"])
    assert code == 0 and '<root BTCPP_format="4" main_tree_to_execute="Main">' in out
    code, out, _ = run(["tree", "export", str(good), "--dot"])
    assert code == 0 and out.startswith("digraph")
    target = tmp_path / "out.xml"
    code, out, _ = run(["tree", "export", str(good), "--xml", "--out", str(target)])
    assert code == 0 and target.read_text().startswith("<?xml")
    code, out, _ = run(["tree", "nodes"])
    assert code == 0 and '<Action ID="Move">' in out and '<Condition ID="IsClear">' in out
    code, out, _ = run(["tree", "show", str(good), "--main-tree", "Check"])
    assert out == "IsClear\n"


def test_export_needs_a_format_and_tree_needs_an_action(good: Path) -> None:
    with pytest.raises(UsageError, match="--xml"):
        parse(["tree", "export", str(good)])
    code, _, err = run(["tree"])
    assert code == 2 and "expected an action" in err
