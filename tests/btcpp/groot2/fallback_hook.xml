<?xml version="1.0" encoding="UTF-8"?>
<!-- Built-ins only: the tree of groot2check.cpp's replace hook on "first_try" (see ../README.md). -->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence name="root_seq">
      <Script code="path := 'none'"/>
      <Fallback name="choose">
        <Sequence name="primary">
          <AlwaysSuccess name="first_try"/>
          <Script name="mark_primary" code="path := 'primary'"/>
        </Sequence>
        <Script name="mark_backup" code="path := 'backup'"/>
      </Fallback>
    </Sequence>
  </BehaviorTree>
</root>
