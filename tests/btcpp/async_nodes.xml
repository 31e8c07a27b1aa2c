<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="n := 0"/>
      <AsyncSequence>
        <Script code="n += 1"/>
        <Script code="n += 1"/>
        <Script code="n += 1"/>
      </AsyncSequence>
      <AsyncFallback>
        <ScriptCondition code="n == 0"/>
        <ScriptCondition code="n == 1"/>
        <Script code="n += 10"/>
      </AsyncFallback>
      <SequenceWithMemory>
        <Script code="m := 1"/>
        <Script code="m += 1"/>
      </SequenceWithMemory>
      <RetryUntilSuccessful num_attempts="5">
        <ScriptCondition code="n += 1; n &gt;= 16"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>
</root>
