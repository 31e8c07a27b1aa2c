<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="n := 0; halted := 0"/>
      <ForceSuccess>
        <KeepRunningUntilFailure _while="n &lt; 3" _onHalted="halted := 1">
          <Script code="n += 1"/>
        </KeepRunningUntilFailure>
      </ForceSuccess>
      <Script code="after := n"/>
    </Sequence>
  </BehaviorTree>
</root>
