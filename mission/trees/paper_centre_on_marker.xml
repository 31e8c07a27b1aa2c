<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Sequence name="PaperCentreOnMarker">
            <TakeOff altitude="1.0"/>
            <CentreOnMarker name="CentreOnTarget" marker="target" threshold_px="50.0" hold_frames="1"/>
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
        <Action ID="Land">
            <description>Land on whatever is below.</description>
        </Action>
        <Action ID="TakeOff">
            <input_port name="altitude" type="double" default="1.0">metres above the surface below</input_port>
            <description>Take off and climb to `altitude` above what is below.</description>
        </Action>
    </TreeNodesModel>
</root>
