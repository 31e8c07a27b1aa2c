<?xml version="1.0" encoding="UTF-8"?>
<!-- Built-ins only, no wall time: the Groot2 reference of groot2check.cpp (see ../README.md). -->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence name="main_seq">
      <Script name="init" code="n := 0; label := 'start'; ratio := 0.1; ok := true"/>
      <LoopBool queue="true" value="{flag}">
        <AlwaysSuccess name="named_leaf"/>
      </LoopBool>
      <AlwaysSuccess/>
      <Inverter>
        <ScriptCondition code="ok == false"/>
      </Inverter>
      <SubTree ID="Counter"/>
      <SubTree ID="Counter" name="second_counter"/>
      <SubTree ID="Setter" name="Setter" value="{x}" factor="2.5"/>
      <SubTree ID="Outer" name="outer" _autoremap="true"/>
      <Fallback name="until_three">
        <ReactiveSequence name="watch">
          <ScriptCondition name="below_three" code="n &lt; 3"/>
          <KeepRunningUntilFailure>
            <Sequence>
              <Script code="n += 1"/>
              <ScriptCondition code="n &lt; 10"/>
            </Sequence>
          </KeepRunningUntilFailure>
        </ReactiveSequence>
        <Script name="halted" code="label := 'halted'"/>
      </Fallback>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Counter">
    <Sequence>
      <Script code="c := 0"/>
      <Repeat num_cycles="3">
        <Script code="c += 1"/>
      </Repeat>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Setter">
    <Script code="value := factor * 2"/>
  </BehaviorTree>
  <BehaviorTree ID="Outer">
    <Sequence>
      <Script code="outer_seen := true"/>
      <SubTree ID="Inner" msg="{label}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Inner">
    <Fallback>
      <ScriptCondition code="msg == 'nope'"/>
      <Script code="seen := msg"/>
    </Fallback>
  </BehaviorTree>
</root>
