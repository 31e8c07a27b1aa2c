<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="k := 0"/>
      <ForceSuccess>
        <ParallelAll max_failures="2">
          <AlwaysFailure/>
          <Script code="k += 1"/>
          <AlwaysFailure/>
        </ParallelAll>
      </ForceSuccess>
      <ParallelAll max_failures="3">
        <AlwaysFailure/>
        <Script code="k += 1"/>
        <AlwaysFailure/>
      </ParallelAll>
      <Parallel success_count="2" failure_count="2">
        <Script code="k += 10"/>
        <AlwaysFailure/>
        <Script code="k += 100"/>
      </Parallel>
    </Sequence>
  </BehaviorTree>
</root>
