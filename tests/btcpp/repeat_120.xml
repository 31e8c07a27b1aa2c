<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="n := 0"/>
      <Repeat num_cycles="120">
        <Script code="n += 1"/>
      </Repeat>
    </Sequence>
  </BehaviorTree>
</root>
