<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="x := 3; r1 := &apos;&apos;; r2 := &apos;&apos;; r3 := 0; r4 := 0"/>
      <IfThenElse>
        <ScriptCondition code="x &gt; 2 &amp;&amp; x &lt; 5"/>
        <Script code="r1 := &apos;then&apos;"/>
        <Script code="r1 := &apos;else&apos;"/>
      </IfThenElse>
      <ForceSuccess>
        <IfThenElse>
          <ScriptCondition code="x == 4"/>
          <Script code="r2 := &apos;then&apos;"/>
        </IfThenElse>
      </ForceSuccess>
      <WhileDoElse>
        <ScriptCondition code="x &lt;= 3"/>
        <Script code="r3 := r3 + 1"/>
        <Script code="r3 := -1"/>
      </WhileDoElse>
      <ForceSuccess>
        <TryCatch>
          <Script code="r4 := 1"/>
          <AlwaysFailure/>
          <Script code="r4 := r4 + 100"/>
        </TryCatch>
      </ForceSuccess>
      <Precondition if="x == 3" else="FAILURE">
        <Script code="p := &apos;ran&apos;"/>
      </Precondition>
      <Precondition if="x == 4" else="SUCCESS">
        <Script code="q := &apos;ran&apos;"/>
      </Precondition>
    </Sequence>
  </BehaviorTree>
</root>
