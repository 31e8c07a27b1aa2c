"""BT.CPP v4 control nodes, checked against the semantics of src/controls/*.cpp."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from behaviours.base import reset_blackboard
from mission.bt import (Fallback, ForceFailure, Parallel, ReactiveFallback, ReactiveSequence, Sequence,
                        SequenceWithMemory, take_wake_up, tick_once)
from tests.test_bt_support import F, R, S, Flag, Scripted, tick


@pytest.fixture(autouse=True)
def clean_blackboard():
    reset_blackboard()
    yield
    reset_blackboard()


# --- Sequence -------------------------------------------------------------------------

def test_sequence_resumes_the_running_child_without_reticking_earlier_ones() -> None:
    a, b, c = Scripted("S"), Scripted("RRS"), Scripted("S")
    seq = Sequence([a, b, c])
    assert [tick(seq) for _ in range(3)] == [R, R, S]
    assert (a.ticks, b.ticks, c.ticks) == (1, 3, 1)


def test_sequence_restarts_from_the_first_child_after_success_and_after_failure() -> None:
    a, b = Scripted("S"), Scripted("SF")
    seq = Sequence([a, b])
    assert tick(seq) == S
    assert tick(seq) == F
    assert a.ticks == 2
    assert tick(seq) == F
    assert a.ticks == 3


def test_sequence_stops_at_a_failure_and_skips_the_rest() -> None:
    a, b, c = Scripted("S"), Scripted("F"), Scripted("S")
    assert tick(Sequence([a, b, c])) == F
    assert c.ticks == 0


def test_sequence_halted_by_its_parent_halts_the_running_child_and_rewinds() -> None:
    a, b = Scripted("S"), Scripted("R")
    seq = Sequence([a, b])
    tick(seq)
    seq.stop(Status.INVALID)
    assert b.halts == 1 and a.halts == 0
    tick(seq)
    assert a.ticks == 2


# --- SequenceWithMemory ---------------------------------------------------------------

def test_sequence_with_memory_does_not_restart_after_a_child_failure() -> None:
    a, b, c = Scripted("S"), Scripted("FS"), Scripted("S")
    seq = SequenceWithMemory([a, b, c])
    # v4 yields after each child that succeeded within the tick (RUNNING + wake-up)
    assert [tick(seq) for _ in range(4)] == [R, F, R, S]
    assert (a.ticks, b.ticks, c.ticks) == (1, 2, 1)   # resumed at b, a was not repeated
    assert tick(seq) == R          # after SUCCESS it starts again from a
    assert a.ticks == 2


def test_sequence_with_memory_under_bt_cpp_tick_once() -> None:
    a, b, c = Scripted("S"), Scripted("FS"), Scripted("S")
    seq = SequenceWithMemory([a, b, c])
    assert tick_once(seq) == F and take_wake_up(seq) is False
    assert tick_once(seq) == S
    assert (a.ticks, b.ticks, c.ticks) == (1, 2, 1)


def test_sequence_with_memory_keeps_its_place_when_halted() -> None:
    a, b = Scripted("S"), Scripted("R")
    seq = SequenceWithMemory([a, b])
    tick(seq, 2)
    seq.stop(Status.INVALID)
    assert b.halts == 1
    tick(seq)
    assert a.ticks == 1 and b.ticks == 2


def test_plain_sequence_does_not_yield() -> None:
    seq = Sequence([Scripted("S"), Scripted("S")])
    assert tick(seq) == S and take_wake_up(seq) is False


# --- ReactiveSequence -----------------------------------------------------------------

def test_reactive_sequence_rechecks_conditions_and_halts_the_running_branch() -> None:
    ok = Flag(True)
    action = Scripted("R")
    seq = ReactiveSequence([ok, action])
    assert [tick(seq) for _ in range(3)] == [R, R, R]
    assert ok.ticks == 3 and action.ticks == 3 and action.halts == 0
    ok.value = False
    assert tick(seq) == F
    assert action.halts == 1 and action.ticks == 3


def test_reactive_sequence_halts_a_later_running_child_when_an_earlier_one_runs() -> None:
    first, second = Scripted("SR"), Scripted("R")
    seq = ReactiveSequence([first, second])
    assert tick(seq) == R
    assert tick(seq) == R
    assert second.halts == 1


def test_reactive_sequence_halts_a_running_subtree_deep_down() -> None:
    ok = Flag(True)
    deep = Scripted("R")
    seq = ReactiveSequence([ok, Sequence([Scripted("S"), ForceFailure(deep)])])
    tick(seq)
    ok.value = False
    assert tick(seq) == F
    assert deep.halts == 1


# --- Fallback / ReactiveFallback ------------------------------------------------------

def test_fallback_resumes_the_running_child_and_succeeds_on_the_first_success() -> None:
    a, b, c = Scripted("F"), Scripted("RS"), Scripted("S")
    fb = Fallback([a, b, c])
    assert [tick(fb) for _ in range(2)] == [R, S]
    assert (a.ticks, b.ticks, c.ticks) == (1, 2, 0)
    tick(fb)
    assert a.ticks == 2            # restarted from the first child


def test_fallback_fails_when_every_child_fails() -> None:
    a, b = Scripted("F"), Scripted("F")
    fb = Fallback([a, b])
    assert tick(fb) == F and tick(fb) == F
    assert a.ticks == 2 and b.ticks == 2


def test_reactive_fallback_is_search_until_found() -> None:
    found = Flag(False)
    pattern = Scripted("R")
    search = ReactiveFallback([found, ForceFailure(pattern)])
    assert [tick(search) for _ in range(3)] == [R, R, R]
    assert found.ticks == 3
    found.value = True
    assert tick(search) == S
    assert pattern.halts == 1 and pattern.ticks == 3


def test_reactive_fallback_fails_when_all_children_fail() -> None:
    assert tick(ReactiveFallback([Flag(False), Scripted("F")])) == F


# --- Parallel -------------------------------------------------------------------------

def test_parallel_defaults_need_every_child_and_do_not_retick_finished_ones() -> None:
    a, b, c = Scripted("S"), Scripted("RS"), Scripted("RRS")
    par = Parallel([a, b, c])
    assert [tick(par) for _ in range(3)] == [R, R, S]
    assert (a.ticks, b.ticks, c.ticks) == (1, 2, 3)


def test_parallel_fails_on_the_first_failure_and_halts_the_running_children() -> None:
    long, quick = Scripted("R"), Scripted("RF")
    par = Parallel([long, quick])
    assert [tick(par) for _ in range(2)] == [R, F]
    assert long.halts == 1


def test_parallel_success_count_one_halts_the_others() -> None:
    long, quick = Scripted("R"), Scripted("RS")
    par = Parallel([long, quick], success_count=1)
    assert [tick(par) for _ in range(2)] == [R, S]
    assert long.halts == 1


def test_parallel_thresholds_count_successes_and_failures() -> None:
    par = Parallel([Scripted("F"), Scripted("S"), Scripted("RS")], success_count=2, failure_count=2)
    assert [tick(par) for _ in range(2)] == [R, S]


def test_parallel_fails_as_soon_as_success_is_impossible() -> None:
    c = Scripted("R")
    par = Parallel([Scripted("F"), Scripted("S"), c], success_count=3, failure_count=2)
    assert tick(par) == F
    assert c.ticks == 0            # v4 checks the thresholds after every child


def test_parallel_negative_counts_are_python_like_indices() -> None:
    par = Parallel([Scripted("S"), Scripted("S"), Scripted("R")], success_count=-2)
    assert tick(par) == S
    assert Parallel.threshold(-1, 3) == 3 and Parallel.threshold(-2, 3) == 2 and Parallel.threshold(2, 3) == 2


def test_parallel_starts_over_after_finishing() -> None:
    a, b = Scripted("S"), Scripted("S")
    par = Parallel([a, b])
    assert tick(par) == S and tick(par) == S
    assert a.ticks == 2


def test_parallel_with_unreachable_threshold_raises_when_ticked() -> None:
    with pytest.raises(RuntimeError, match="cannot reach"):
        tick(Parallel([Scripted("S")], success_count=2))


def test_halting_the_root_reaches_every_running_leaf() -> None:
    leaves = [Scripted("R"), Scripted("R"), Scripted("R")]
    root = Sequence([Scripted("S"), Parallel([leaves[0], ReactiveSequence([Flag(True), leaves[1]]), leaves[2]])])
    tick(root)
    root.stop(Status.INVALID)
    assert [leaf.halts for leaf in leaves] == [1, 1, 1]
    assert all(leaf.status == Status.INVALID for leaf in leaves)


# --- SKIPPED is its own outcome -------------------------------------------------------

class EndsIdle(Scripted):
    """A leaf whose update() returns INVALID: no status at all."""

    def update(self) -> Status:
        self.ticks += 1
        return Status.INVALID


@pytest.mark.parametrize("parent", [Sequence, Fallback, ReactiveSequence, ReactiveFallback])
def test_a_child_that_ends_its_tick_invalid_is_an_error_not_a_skip(parent) -> None:
    """BT.CPP throws when a child returns IDLE; cosearch used to count it as SKIPPED (both
    read INVALID), so a Sequence would step over it and succeed."""
    tree = parent([EndsIdle("S", name="Broken"), Scripted("S")])
    with pytest.raises(RuntimeError, match=r"^Broken ended its tick with no status \(INVALID\)"):
        tick(tree)


def test_a_skipped_child_is_still_stepped_over() -> None:
    from mission.bt import attach_conditions

    skipped, after = Scripted("S", name="skipped"), Scripted("S")
    attach_conditions(skipped, {"_skipIf": "true"})
    seq = Sequence([skipped, after])
    assert tick(seq) == S and skipped.ticks == 0 and after.ticks == 1
    alone = Scripted("S")
    attach_conditions(alone, {"_skipIf": "true"})
    assert tick(Sequence([alone])) == Status.INVALID          # all skipped: the Sequence is SKIPPED
