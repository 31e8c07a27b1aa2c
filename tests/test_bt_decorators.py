"""BT.CPP v4 decorators, checked against src/decorators/*.cpp; Timeout and Delay on a fake
mission clock."""

from __future__ import annotations

import time

import pytest
from py_trees.common import Status

from behaviours.base import reset_blackboard
from mission.bt import (SKIPPED, Delay, Fallback, ForceFailure, ForceSuccess, Inverter, KeepRunningUntilFailure,
                        Parallel, ReactiveSequence, Repeat, RetryUntilSuccessful, RunOnce, Sequence, Timeout,
                        take_wake_up, tick_once)
from tests.test_bt_support import F, R, S, Flag, Scripted, tick


@pytest.fixture(autouse=True)
def clean_blackboard():
    reset_blackboard()
    yield
    reset_blackboard()


class FakeClock:
    """The mission clock, advanced by hand."""

    def __init__(self) -> None:
        self.ns = 1_000_000_000

    def __call__(self) -> int:
        return self.ns

    def advance_ms(self, ms: float) -> None:
        self.ns += int(ms * 1_000_000)


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    """A fake mission clock; any read of the wall clock during the test fails it."""
    def no_wall_clock(*_: object) -> float:
        raise AssertionError("the wall clock was read")
    for name in ("time", "time_ns", "monotonic", "monotonic_ns", "perf_counter", "perf_counter_ns"):
        monkeypatch.setattr(time, name, no_wall_clock)
    return FakeClock()


@pytest.mark.parametrize("cls, results", [
    (Inverter, {S: F, F: S, R: R}),
    (ForceSuccess, {S: S, F: S, R: R}),
    (ForceFailure, {S: F, F: F, R: R}),
    (KeepRunningUntilFailure, {S: R, F: F, R: R}),
])
def test_status_mapping_decorators(cls: type, results: dict[Status, Status]) -> None:
    for child_status, expected in results.items():
        assert tick(cls(Scripted([child_status]))) == expected


def test_keep_running_until_failure_reticks_the_child_after_each_success() -> None:
    child = Scripted("SSF")
    node = KeepRunningUntilFailure(child)
    assert [tick(node) for _ in range(3)] == [R, R, F]
    assert child.inits == 3


def test_decorator_halt_reaches_the_child() -> None:
    child = Scripted("R")
    node = Inverter(child)
    tick(node)
    node.stop(Status.INVALID)
    assert child.halts == 1


# --- RetryUntilSuccessful / Repeat ----------------------------------------------------

def test_retry_gives_num_attempts_attempts_one_per_tick() -> None:
    child = Scripted("F")
    node = RetryUntilSuccessful(child, num_attempts=3)
    assert [tick(node) for _ in range(3)] == [R, R, F]
    assert child.ticks == 3
    assert tick(node) == R         # a new run starts counting again
    assert child.ticks == 4


def test_retry_succeeds_as_soon_as_the_child_does() -> None:
    child = Scripted("FFS")
    node = RetryUntilSuccessful(child, num_attempts=5)
    assert [tick(node) for _ in range(3)] == [R, R, S]


def test_retry_after_a_running_child_fails_retries_in_the_same_tick() -> None:
    child = Scripted("RFS")
    node = RetryUntilSuccessful(child, num_attempts=2)
    assert tick(node) == R
    assert tick(node) == S         # F after RUNNING: v4 loops at once
    assert child.ticks == 3


def test_retry_minus_one_is_forever_and_halt_resets_the_count() -> None:
    child = Scripted("F")
    node = RetryUntilSuccessful(child, num_attempts=-1)
    assert all(tick(node) == R for _ in range(50))
    node.stop(Status.INVALID)
    assert node._tries == 0


def test_repeat_needs_num_cycles_successes() -> None:
    child = Scripted("S")
    node = Repeat(child, num_cycles=3)
    assert [tick(node) for _ in range(3)] == [R, R, S]
    assert child.ticks == 3


def test_repeat_fails_when_the_child_fails_and_restarts_its_count() -> None:
    child = Scripted("SF" + "S" * 10)
    node = Repeat(child, num_cycles=3)
    assert [tick(node) for _ in range(2)] == [R, F]
    assert [tick(node) for _ in range(3)] == [R, R, S]


def test_loops_yield_with_a_wake_up_and_tick_once_finishes_them() -> None:
    child = Scripted("S")
    node = Repeat(child, num_cycles=3)
    assert tick(node) == R and take_wake_up(node) is True
    assert tick_once(node) == S and child.ticks == 3
    retry = RetryUntilSuccessful(Scripted("FFS"), num_attempts=5)
    assert tick_once(retry) == S


def test_tick_once_rechecks_reactive_conditions_between_cycles() -> None:
    # BT.CPP re-ticks from the root on a wake-up, so a ReactiveSequence above a loop
    # re-evaluates its condition before every cycle.
    ok = Flag(True)
    root = ReactiveSequence([ok, Repeat(Scripted("S"), num_cycles=4)])
    assert tick_once(root) == S
    assert ok.ticks == 4


def test_tick_once_has_no_cap_on_synchronous_loops() -> None:
    # BT.CPP's Tree::tickOnce() re-ticks for as long as wake-ups come: 120 cycles, one call
    child = Scripted("S" * 120)
    assert tick_once(Repeat(child, num_cycles=120)) == S
    assert child.ticks == 120


def test_repeat_minus_one_never_finishes() -> None:
    node = Repeat(Scripted("S"), num_cycles=-1)
    assert all(tick(node) == R for _ in range(50))


def test_repeat_of_a_running_child_counts_each_completion() -> None:
    child = Scripted("RSRS")
    node = Repeat(child, num_cycles=2)
    assert [tick(node) for _ in range(2)] == [R, R]
    assert child.ticks == 3        # S after RUNNING: v4 starts the next cycle at once
    assert tick(node) == S


# --- Timeout / Delay on the mission clock ---------------------------------------------

def test_timeout_halts_the_child_after_msec_of_mission_time(clock: FakeClock) -> None:
    child = Scripted("R")
    node = Timeout(child, msec=1000)
    node.setup(now_ns=clock)
    assert tick(node) == R
    clock.advance_ms(999)
    assert tick(node) == R
    clock.advance_ms(1)
    assert tick(node) == F
    assert child.halts == 1 and child.ticks == 2


def test_timeout_passes_the_child_result_and_rearms(clock: FakeClock) -> None:
    child = Scripted("RS" * 3)
    node = Timeout(child, msec=100)
    node.setup(now_ns=clock)
    for _ in range(3):
        assert tick(node) == R
        clock.advance_ms(90)
        assert tick(node) == S     # each run has its own 100 ms


def test_timeout_zero_never_fires(clock: FakeClock) -> None:
    node = Timeout(Scripted("R"), msec=0)
    node.setup(now_ns=clock)
    for _ in range(5):
        clock.advance_ms(10_000)
        assert tick(node) == R


def test_timeout_is_independent_of_wall_time(clock: FakeClock) -> None:
    # Many ticks with the mission clock standing still never time out.
    node = Timeout(Scripted("R"), msec=1)
    node.setup(now_ns=clock)
    assert all(tick(node) == R for _ in range(200))


def test_timeout_without_a_clock_says_so() -> None:
    with pytest.raises(RuntimeError, match="mission clock"):
        tick(Timeout(Scripted("R"), msec=10))


def test_delay_waits_then_ticks_the_child(clock: FakeClock) -> None:
    child = Scripted("RS")
    node = Delay(child, delay_msec=500)
    node.setup(now_ns=clock)
    assert tick(node) == R
    clock.advance_ms(499)
    assert tick(node) == R and child.ticks == 0
    clock.advance_ms(1)
    assert tick(node) == R and child.ticks == 1
    assert tick(node) == S
    assert tick(node) == R and child.ticks == 2   # the next run waits again


def test_delay_halted_forgets_its_start(clock: FakeClock) -> None:
    node = Delay(Scripted("S"), delay_msec=100)
    node.setup(now_ns=clock)
    tick(node)
    clock.advance_ms(80)
    node.stop(Status.INVALID)
    clock.advance_ms(80)
    assert tick(node) == R         # 0 ms into the new run


def test_delay_zero_ticks_the_child_at_once(clock: FakeClock) -> None:
    node = Delay(Scripted("S"), delay_msec=0)
    node.setup(now_ns=clock)
    assert tick(node) == S


def test_the_clock_reaches_nested_decorators_through_tree_setup(clock: FakeClock) -> None:
    import py_trees
    child = Scripted("R")
    tree = py_trees.trees.BehaviourTree(Sequence([Delay(Timeout(child, msec=50), delay_msec=10)]))
    tree.setup(now_ns=clock, context=object())
    tree.tick()
    clock.advance_ms(10)
    tree.tick()
    clock.advance_ms(50)
    tree.tick()
    assert tree.root.status == F and child.halts == 1


# --- RunOnce --------------------------------------------------------------------------

def test_run_once_then_skip_is_skipped_by_a_sequence() -> None:
    once, after = Scripted("RS"), Scripted("S")
    seq = Sequence([RunOnce(once), after])
    assert [tick(seq) for _ in range(4)] == [R, S, S, S]
    assert once.ticks == 2 and after.ticks == 3


def test_run_once_skipped_in_a_fallback_moves_on() -> None:
    once, other = Scripted("S"), Scripted("F")
    fb = Fallback([RunOnce(once), other])
    assert tick(fb) == S and other.ticks == 0
    assert tick(fb) == F and other.ticks == 1


def test_run_once_without_skip_repeats_its_first_result() -> None:
    once, other = Scripted("SF"), Scripted("S")
    fb = Fallback([RunOnce(once, then_skip=False), other])
    assert [tick(fb) for _ in range(3)] == [S, S, S]
    assert once.ticks == 1 and other.ticks == 0


def test_only_skipped_children_make_a_skipped_control() -> None:
    seq = Sequence([RunOnce(Scripted("S"))])
    assert tick(seq) == S
    assert tick(seq) == SKIPPED
    par = Parallel([RunOnce(Scripted("S")), Scripted("RS")])
    assert tick(par) == R and tick(par) == S


def test_run_once_is_not_rearmed_by_a_halt() -> None:
    once = Scripted("S")
    node = RunOnce(once)
    tick(node)
    node.stop(Status.INVALID)
    assert tick(node) == SKIPPED and once.ticks == 1
