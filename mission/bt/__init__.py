"""BehaviorTree.CPP v4 control nodes, decorators and built-in leaves on py_trees.

Names, ports and semantics are BT.CPP v4's (4.10's BehaviorTreeFactory built-ins), so a
tree edited in Groot2 runs the same here. The scripting language is mission.bt.script.
"""

from mission.bt.actions import AlwaysFailure, AlwaysSuccess, SetBlackboard, Sleep, UnsetBlackboard
from mission.bt.branching import SWITCHES, IfThenElse, Switch2, Switch3, Switch4, Switch5, Switch6, TryCatch, WhileDoElse
from mission.bt.controls import (SKIPPED, AsyncFallback, AsyncSequence, Control, Fallback, ReactiveFallback,
                                 ReactiveSequence, Sequence, SequenceWithMemory, emit_wake_up, halt, take_wake_up,
                                 tick_once)
from mission.bt.decorators import (Decorator, Delay, ForceFailure, ForceSuccess, Inverter, KeepRunningUntilFailure,
                                   Repeat, RetryUntilSuccessful, RunOnce, SubTree, Timeout)
from mission.bt.loops import LOOPS, LoopBool, LoopDouble, LoopInt, LoopString
from mission.bt.parallel import Parallel, ParallelAll
from mission.bt.scripted import Precondition, ScriptCondition, ScriptNode, attach_conditions, conditions_of
from mission.bt.updated import SkipUnlessUpdated, WaitValueUpdate, WasEntryUpdated

CONTROLS = (Fallback, AsyncFallback, Sequence, AsyncSequence, SequenceWithMemory, Parallel, ParallelAll,
            ReactiveSequence, ReactiveFallback, IfThenElse, WhileDoElse, TryCatch, *SWITCHES)
DECORATORS = (Inverter, RetryUntilSuccessful, KeepRunningUntilFailure, Repeat, Timeout, Delay, RunOnce, ForceSuccess,
              ForceFailure, Precondition, *LOOPS, SkipUnlessUpdated, WaitValueUpdate)
ACTIONS = (AlwaysSuccess, AlwaysFailure, ScriptNode, ScriptCondition, SetBlackboard, Sleep, UnsetBlackboard,
           WasEntryUpdated)

__all__ = [
    "SKIPPED", "halt", "emit_wake_up", "take_wake_up", "tick_once", "attach_conditions", "conditions_of",
    "Control", "Decorator", "CONTROLS", "DECORATORS", "ACTIONS",
    "Fallback", "AsyncFallback", "Sequence", "AsyncSequence", "SequenceWithMemory", "Parallel", "ParallelAll",
    "ReactiveSequence", "ReactiveFallback", "IfThenElse", "WhileDoElse", "TryCatch",
    "Switch2", "Switch3", "Switch4", "Switch5", "Switch6",
    "Inverter", "RetryUntilSuccessful", "KeepRunningUntilFailure", "Repeat", "Timeout", "Delay", "RunOnce",
    "ForceSuccess", "ForceFailure", "Precondition", "LoopInt", "LoopBool", "LoopDouble", "LoopString",
    "SkipUnlessUpdated", "WaitValueUpdate", "SubTree",
    "AlwaysSuccess", "AlwaysFailure", "ScriptNode", "ScriptCondition", "SetBlackboard", "Sleep", "UnsetBlackboard",
    "WasEntryUpdated",
]
