<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="a := 1; b := 0; c := 0; d := 0; e := 0; f := 0"/>
      <AlwaysFailure _skipIf="a == 1"/>
      <AlwaysFailure _successIf="a &gt; 0" _onSuccess="b := 10"/>
      <ForceSuccess>
        <AlwaysSuccess _failureIf="a != 0" _onFailure="c := 20" _post="d := d + 1"/>
      </ForceSuccess>
      <Script code="e := 5" _while="a &lt; 1"/>
      <Fallback>
        <AlwaysFailure _onFailure="f := f + 1" _post="f := f * 10"/>
        <AlwaysSuccess _onSuccess="f := f + 2"/>
      </Fallback>
      <Sequence _skipIf="true">
        <Script code="never := 1"/>
      </Sequence>
    </Sequence>
  </BehaviorTree>
</root>
