<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="pattern := &apos;square&apos;; chosen := -1"/>
      <Switch3 variable="{pattern}" case_1="lawnmower" case_2="square" case_3="spiral">
        <Script code="chosen := 1"/>
        <Script code="chosen := 2"/>
        <Script code="chosen := 3"/>
        <Script code="chosen := 0"/>
      </Switch3>
      <Script code="pattern := &apos;3&apos;"/>
      <Switch2 variable="{pattern}" case_1="three" case_2=" 3">
        <Script code="second := 1"/>
        <Script code="second := 2"/>
        <Script code="second := 0"/>
      </Switch2>
      <Switch2 variable="RIGHT" case_1="1" case_2="2">
        <Script code="third := 1"/>
        <Script code="third := 2"/>
        <Script code="third := 0"/>
      </Switch2>
    </Sequence>
  </BehaviorTree>
</root>
