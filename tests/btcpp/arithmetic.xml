<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Script code="a := 3; b := a / 2; c := &apos;x&apos; .. a; d := 0x10 | 1; e := a &gt; 2 ? &apos;big&apos; : &apos;small&apos;; a += 2"/>
      <Script code="f := -a * 2 + 1; g := !(a == 5); h := 1 &lt; 2 &lt; 3; i := (2 + 3) * 4 - 6 / 3; j := ~5 &amp; 7; k := 5 ^ 3"/>
      <Script code="s := &apos;ab&apos; + &apos;cd&apos;; t := &apos;v&apos; .. 2.5; u := LEFT; v := RIGHT == 2; w := &apos;2&apos; == 2"/>
      <Script code="num := 7; num = &apos;RIGHT&apos;; real := 1.5; real *= 3; @root_key := 42"/>
    </Sequence>
  </BehaviorTree>
</root>
