<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Sequence name="PaperForwardSearch">
            <TakeOff altitude="1.0"/>
            <ReactiveFallback name="SearchTarget">
                <MarkerVisible name="TargetVisible" marker="target"/>
                <ForceFailure name="ForwardLegUnfound">
                    <FlyLeg name="ForwardLeg" direction="forward" distance="3.0"/>
                </ForceFailure>
            </ReactiveFallback>
            <CentreOnMarker name="CentreOnTarget" marker="target" threshold_px="50.0" hold_frames="1"/>
            <Hover name="HoverOverTarget" duration="2.0" marker="target"/>
            <Land/>
        </Sequence>
    </BehaviorTree>
    <TreeNodesModel>
        <Action ID="CentreOnMarker">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <input_port name="threshold_px" type="double" default="50.0">success radius (px) around the centring point: the camera's principal point (config centre)</input_port>
            <input_port name="hold_frames" type="int" default="3">consecutive frames within the threshold</input_port>
            <input_port name="lost_timeout" type="double" default="2.0">seconds without the marker before failing</input_port>
            <input_port name="brake" type="bool" default="false">hover (the firmware brakes) while arriving too fast to stop over the marker; for a law without damping (kd 0, the paper's)</input_port>
            <input_port name="descend_to" type="double" default="0.0">also descend to this altitude (m) while centring; 0 = hold</input_port>
            <description>Fly over the named marker's centre by P control on its pixel error (paper eq. 1-4).</description>
        </Action>
        <Action ID="FlyLeg">
            <input_port name="direction" type="std::string" default="forward">forward, back, left, right or an angle like 45deg</input_port>
            <input_port name="distance" type="double" default="0.0">metres along the leg (or set duration)</input_port>
            <input_port name="duration" type="double" default="0.0">seconds along the leg (or set distance)</input_port>
            <input_port name="offset_px" type="double" default="100.0">imagined marker's distance from the image centre</input_port>
            <input_port name="frame" type="std::string" default="takeoff">the legs' frame: takeoff (the take-off heading, whatever a leaf did to the yaw since) or heading (the heading when this flight starts)</input_port>
            <description>Fly one leg toward an imagined marker `offset_px` from the image centre.</description>
        </Action>
        <Action ID="Hover">
            <input_port name="duration" type="double">seconds</input_port>
            <input_port name="marker" type="std::string" default="">hold over this marker while it is in view (optional)</input_port>
            <description>Hover for `duration` seconds of mission time, optionally holding over a marker.</description>
        </Action>
        <Action ID="Land">
            <description>Land on whatever is below.</description>
        </Action>
        <Condition ID="MarkerVisible">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Is the named marker in this tick's frame?</description>
        </Condition>
        <Action ID="TakeOff">
            <input_port name="altitude" type="double" default="1.0">metres above the surface below</input_port>
            <description>Take off and climb to `altitude` above what is below.</description>
        </Action>
    </TreeNodesModel>
</root>
