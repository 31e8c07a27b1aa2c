"""A pytest helper: hold recorded missions as regression tests.

    from mission.testing import assert_replays

    def test_search_still_flies_the_same():
        assert_replays("tests/missions/search.mcap")                 # the attached tree
        assert_replays("tests/missions/search.mcap", tree="mission/trees/forward_search.xml")
"""

from __future__ import annotations

from pathlib import Path

from logs.replay import ReplayReport
from mission.replay import check


def assert_replays(path: str | Path, tree: str | Path | None = None) -> ReplayReport:
    """Replay the log (with its own tree, or `tree`) and fail with the first divergence
    unless every command and node status is identical. Returns the report."""
    report = check(path, tree)
    if not report.identical:
        raise AssertionError(f"{path}: {report.summary()}")
    return report
