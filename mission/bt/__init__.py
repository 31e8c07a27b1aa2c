"""BehaviorTree.CPP v4 control nodes, decorators and built-in leaves on py_trees.

Names, ports and semantics are BT.CPP v4's, so a tree edited in Groot2 runs the same here.
"""

from mission.bt.actions import AlwaysFailure, AlwaysSuccess, SetBlackboard
from mission.bt.controls import (SKIPPED, Control, Fallback, Parallel, ReactiveFallback, ReactiveSequence,
                                 Sequence, SequenceWithMemory, emit_wake_up, halt, take_wake_up, tick_once)
from mission.bt.decorators import (Decorator, Delay, ForceFailure, ForceSuccess, Inverter, KeepRunningUntilFailure,
                                   Repeat, RetryUntilSuccessful, RunOnce, SubTree, Timeout)

CONTROLS = (Sequence, ReactiveSequence, SequenceWithMemory, Fallback, ReactiveFallback, Parallel)
DECORATORS = (Inverter, ForceSuccess, ForceFailure, RetryUntilSuccessful, Repeat, Timeout, Delay,
              KeepRunningUntilFailure, RunOnce)
ACTIONS = (AlwaysSuccess, AlwaysFailure, SetBlackboard)

__all__ = [
    "SKIPPED", "halt", "emit_wake_up", "take_wake_up", "tick_once", "Control", "Decorator", "CONTROLS", "DECORATORS", "ACTIONS",
    "Sequence", "ReactiveSequence", "SequenceWithMemory", "Fallback", "ReactiveFallback", "Parallel",
    "Inverter", "ForceSuccess", "ForceFailure", "RetryUntilSuccessful", "Repeat", "Timeout", "Delay",
    "KeepRunningUntilFailure", "RunOnce", "SubTree", "AlwaysSuccess", "AlwaysFailure", "SetBlackboard",
]
