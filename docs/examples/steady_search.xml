<?xml version="1.0"?>
<!-- The worked example of docs/leaves.md: the paper's forward search, return and land, with
     two leaves of your own (docs/examples/steady_leaves.py). The command that flies it is
     in docs/leaves.md. -->
<root BTCPP_format="4" main_tree_to_execute="SteadySearch">
  <BehaviorTree ID="SteadySearch">
    <Sequence>
      <TakeOff altitude="1.0"/>
      <GoToAltitude name="ClimbToSearch" altitude="1.3"/>
      <ReactiveFallback name="SearchUntilSteady">
        <MarkerSteady marker="target" seconds="0.3"/>
        <ForceFailure>
          <FlyLeg name="ForwardLeg" direction="forward" distance="3.0"/>
        </ForceFailure>
      </ReactiveFallback>
      <CentreOnMarker name="CentreOnTarget" marker="target" brake="true"/>
      <ReverseTrajectory/>
      <GoToAltitude name="DescendToPad" altitude="1.0"/>
      <CentreOnMarker name="CentreOnHome" marker="home" threshold_px="30" hold_frames="15" brake="true" descend_to="0.45"/>
      <Land/>
    </Sequence>
  </BehaviorTree>
</root>
