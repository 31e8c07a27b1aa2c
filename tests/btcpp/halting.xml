<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="ticks := 0; halted := 0; skipped := 0"/>
      <ReactiveSequence>
        <ScriptCondition code="ticks &lt; 3"/>
        <KeepRunningUntilFailure _onHalted="halted += 1">
          <Script code="ticks += 1"/>
        </KeepRunningUntilFailure>
      </ReactiveSequence>
    </Sequence>
  </BehaviorTree>
</root>
