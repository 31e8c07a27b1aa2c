"""One base for cosearch's own errors (robots.errors.CosearchError), which the command line
catches once: a new error class cannot be forgotten by the CLI and end in a traceback."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import behaviours
import logs
import mission
import robots
from mission.cli import main
from robots.errors import CosearchError

# control/ and perception/ import nothing of ours: their one error is a ValueError that
# the layers above turn into a CosearchError.
LAYER_ERRORS = {"control.coverage.PlanError"}


def _modules():
    for package in (robots, behaviours, logs, mission):
        yield package
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if info.name.endswith("__main__"):
                continue
            yield importlib.import_module(info.name)


def test_every_error_class_of_cosearch_is_a_cosearch_error():
    found = {}
    for module in _modules():
        for name, cls in vars(module).items():
            if inspect.isclass(cls) and issubclass(cls, Exception) and cls.__module__ == module.__name__ \
                    and name.endswith("Error"):
                found[f"{module.__name__}.{name}"] = cls
    assert len(found) >= 15, sorted(found)
    strays = sorted(name for name, cls in found.items() if not issubclass(cls, CosearchError))
    assert strays == [], f"error classes outside CosearchError: {strays}"


def test_the_command_line_turns_any_cosearch_error_into_one_sentence_and_exit_2(monkeypatch, capsys):
    import argparse

    class NewError(CosearchError):
        """An error a future module adds."""

    def handler(args):
        raise NewError("tree.xml: something new went wrong")

    class Parser:
        def parse_args(self, argv):
            return argparse.Namespace(command="anything", handler=handler)

    monkeypatch.setattr("mission.cli.build_parser", Parser)
    assert main(["anything"]) == 2
    assert capsys.readouterr().err == "cosearch: tree.xml: something new went wrong\n"


@pytest.mark.parametrize("cls", [CosearchError])
def test_a_cosearch_error_is_still_a_value_error(cls):
    assert issubclass(cls, ValueError)
