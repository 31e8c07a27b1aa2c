"""Write mission/charts/*.scxml: the paper's search patterns as statecharts, one state per
leg (from control.patterns' generators, so a chart flies its tree's geometry), and a
mission chart for each (`python -m mission.charts_gen`).

A mission chart: the CoBot drives to the office, the drone takes off; a parallel state
runs the task (the pattern chart until the target is seen, centring on it, a 2 s hover)
beside a watch region (battery low or link lost sends the drone home at once); then the
return_home.xml tree flies home and lands. Successful at `landed`, failed at `failed`.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from control import default_patterns
from mission.builders import return_home_and_land
from mission.missions import mission_registry
from mission.xml import export_tree

# name -> (pattern, parameters, the bundled tree that flies it)
PATTERNS = {
    "square": ("square", {"side": 2.0}, "square_search"),
    "lawnmower": ("lawnmower", {"width": 1.6, "length": 2.4, "spacing": 0.4}, "lawnmower_search"),
    "expanding_square": ("expanding_square", {"step": 0.7, "legs": 10}, "expanding_square_search"),
}
HEAD = '<?xml version="1.0" encoding="UTF-8"?>\n'
SCXML = 'xmlns="http://www.w3.org/2005/07/scxml" version="1.0"'


def _direction(angle: float) -> str:
    named = {0: "forward", 90: "left", 180: "back", -90: "right", 270: "right", -180: "back"}
    degrees = round(math.degrees(angle), 6)
    return named.get(int(degrees), f"{degrees:g}deg") if float(degrees).is_integer() else f"{degrees:g}deg"


def pattern_chart(name: str) -> str:
    pattern, params, tree = PATTERNS[name]
    legs = default_patterns().legs(pattern, **params)
    spec = ", ".join(f"{k} {v:g}" for k, v in params.items())
    lines = [HEAD, f"<!-- The {pattern} pattern ({spec}) as a statechart: one state per leg, each a FlyLeg at\n"
                   f"     the imagined-marker offset of {legs[0].offset_px:g} px (control.patterns.{pattern}_legs; "
                   f"the tree {tree} flies\n     the same legs). Written by python -m mission.charts_gen. -->\n",
             f'<scxml {SCXML} name="{pattern.title().replace("_", "")}Pattern" initial="leg_1">\n']
    for i, leg in enumerate(legs, start=1):
        target = f"leg_{i + 1}" if i < len(legs) else "flown"
        lines += [f'  <state id="leg_{i}">\n',
                  f'    <invoke type="cosearch" id="leg_{i}" src="node:FlyLeg">\n',
                  f'      <param name="direction" expr="\'{_direction(leg.direction)}\'"/>\n',
                  f'      <param name="distance" expr="{leg.distance_m:g}"/>\n',
                  '    </invoke>\n',
                  f'    <transition event="done.invoke.leg_{i}" target="{target}"/>\n',
                  f'    <transition event="error.invoke.leg_{i}" target="failed"/>\n',
                  '  </state>\n']
    lines += ['  <final id="flown"/>\n', '  <final id="failed"/>\n', '</scxml>\n']
    return "".join(lines)


def mission_chart(name: str) -> str:
    pattern, params, tree = PATTERNS[name]
    return f'''{HEAD}<!-- The {tree} mission as a statechart: drive to the office, take off, fly the
     {pattern} pattern chart ({name}_pattern.scxml) until the target is seen, centre and
     hover over it, then fly home (return_home.xml) and land on the CoBot. A parallel
     region watches the battery and the link beside the task: either sends the drone home.
     Written by python -m mission.charts_gen. -->
<scxml {SCXML} name="{tree.title().replace("_", "")}Chart" initial="drive">
  <state id="drive">
    <invoke type="cosearch" id="drive" src="node:CoBotNavigate">
      <param name="goal" expr="'office'"/>
    </invoke>
    <transition event="done.invoke.drive" target="take_off"/>
    <transition event="error.invoke.drive" target="failed"/>
  </state>
  <state id="take_off">
    <invoke type="cosearch" id="take_off" src="node:TakeOff">
      <param name="altitude" expr="1.0"/>
    </invoke>
    <transition event="done.invoke.take_off" target="flying"/>
    <transition event="error.invoke.take_off" target="failed"/>
  </state>
  <parallel id="flying">
    <state id="task" initial="search">
      <state id="search">
        <invoke type="cosearch" id="pattern" src="{name}_pattern.scxml"/>
        <transition event="marker.target.seen" target="centre"/>
        <transition event="done.invoke.pattern" target="searched"/>
        <transition event="error.invoke.pattern" target="searched"/>
      </state>
      <state id="centre">
        <invoke type="cosearch" id="centre" src="node:CentreOnMarker">
          <param name="marker" expr="'target'"/>
          <param name="brake" expr="true"/>
        </invoke>
        <transition event="done.invoke.centre" target="hover"/>
        <transition event="error.invoke.centre" target="searched"/>
      </state>
      <state id="hover">
        <invoke type="cosearch" id="hover" src="node:Hover">
          <param name="duration" expr="2.0"/>
          <param name="marker" expr="'target'"/>
        </invoke>
        <transition event="done.invoke.hover" target="searched"/>
      </state>
      <final id="searched"/>
    </state>
    <state id="watch" initial="nominal">
      <state id="nominal">
        <transition event="battery.low" target="battery_low"/>
        <transition event="link.lost" target="link_lost"/>
      </state>
      <final id="battery_low"/>
      <final id="link_lost"/>
    </state>
    <transition event="done.state.task" target="home"/>
    <transition event="done.state.watch" target="home"/>
  </parallel>
  <state id="home">
    <invoke type="cosearch" id="home" src="return_home.xml"/>
    <transition event="done.invoke.home" target="landed"/>
    <transition event="error.invoke.home" target="failed"/>
  </state>
  <final id="landed"/>
  <final id="failed"/>
</scxml>
'''


def main() -> int:
    folder = Path(__file__).parent / "charts"
    (folder / "return_home.xml").write_text(export_tree(return_home_and_land(), mission_registry()), encoding="utf-8")
    for name in PATTERNS:
        (folder / f"{name}_pattern.scxml").write_text(pattern_chart(name), encoding="utf-8")
        (folder / f"{name}_chart.scxml").write_text(mission_chart(name), encoding="utf-8")
        print(f"wrote {folder}/{name}_pattern.scxml and {name}_chart.scxml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
