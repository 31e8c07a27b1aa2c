<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <SetBlackboard value="5" output_key="five"/>
      <SetBlackboard value="six" output_key="word"/>
      <Script code="gone := 1; counter := 0"/>
      <UnsetBlackboard key="gone"/>
      <Script code="updates := 0; seen := 0; counter += 1"/>
      <WasEntryUpdated entry="counter" _onSuccess="updates += 1"/>
      <ForceSuccess>
        <WasEntryUpdated entry="{counter}" _onSuccess="updates += 1"/>
      </ForceSuccess>
      <SkipUnlessUpdated entry="seen">
        <Script code="seen += 1"/>
      </SkipUnlessUpdated>
      <SkipUnlessUpdated entry="seen">
        <Script code="seen += 1"/>
      </SkipUnlessUpdated>
      <RunOnce then_skip="true">
        <Script code="once := 1"/>
      </RunOnce>
      <Inverter>
        <KeepRunningUntilFailure>
          <ScriptCondition code="seen += 1; seen &lt; 4"/>
        </KeepRunningUntilFailure>
      </Inverter>
    </Sequence>
  </BehaviorTree>
</root>
