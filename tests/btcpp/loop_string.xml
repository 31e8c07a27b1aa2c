<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="path := &apos;&apos;; legs := 0"/>
      <LoopString queue="north;east;south;west" value="{dir}">
        <Script code="path := path .. dir .. &apos;,&apos;; legs += 1"/>
      </LoopString>
      <LoopInt queue="1;2;3" value="{i}">
        <Script code="legs += i"/>
      </LoopInt>
      <LoopDouble queue="0.5;0.25" value="{x}">
        <Script code="half := x"/>
      </LoopDouble>
      <LoopBool queue="true;false" value="{flag}" if_empty="SUCCESS">
        <Script code="last_flag := flag"/>
      </LoopBool>
      <LoopString queue="" value="{none}" if_empty="FAILURE">
        <AlwaysSuccess/>
      </LoopString>
    </Sequence>
  </BehaviorTree>
</root>
