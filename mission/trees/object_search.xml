<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Fallback name="ObjectSearch">
            <Sequence name="SearchEveryArea">
                <SearchAreas name="AreasToSearch" areas="{areas}"/>
                <LoopString name="EachArea" queue="{areas}" if_empty="FAILURE" value="{area}">
                    <Sequence name="SearchNextArea">
                        <SubTree ID="SearchArea" name="SearchThisArea" area="{area}"/>
                        <Inverter name="NotFoundYet">
                            <MarkerCentred name="TargetCentredHere" marker="target"/>
                        </Inverter>
                    </Sequence>
                </LoopString>
            </Sequence>
            <MarkerCentred name="TargetFound" marker="target"/>
        </Fallback>
    </BehaviorTree>
    <BehaviorTree ID="SearchArea">
        <ForceSuccess name="SearchOneArea">
            <RetryUntilSuccessful name="FlyUntilCovered" num_attempts="4">
                <Sequence name="FlyOverArea">
                    <TimeOk name="TimeForAFlight"/>
                    <BeginArea area="{area}"/>
                    <PlanCoverage name="PlanFlight" area="{area}" altitude="1.0" overlap="0.1" offset_px="150.0" stop="{stop}" points="{points}" flight_s="{flight_s}" rows="{rows}"/>
                    <Fallback name="EnoughBattery">
                        <BatteryFor name="BatteryForFlight" seconds="{flight_s}"/>
                        <Sequence name="Recharge">
                            <CoBotNavigate name="DriveToDock" goal="dock"/>
                            <ChargeBattery to_pct="95.0"/>
                        </Sequence>
                    </Fallback>
                    <CoBotNavigate name="DriveToArea" goal="{stop}"/>
                    <TakeOff altitude="1.0"/>
                    <Fallback name="AnchorOnMap">
                        <AnchorOnPad marker="home" unseen="fail"/>
                        <Sequence name="FindPadThenAnchor">
                            <ForceSuccess name="LookForPadOnce">
                                <ReactiveFallback name="SearchForPad">
                                    <MarkerVisible name="HomeVisible" marker="home"/>
                                    <ForceFailure name="LookForPadUnfound">
                                        <FollowPattern name="LookForPad" pattern="expanding_square" step="0.3" legs="8"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                            </ForceSuccess>
                            <AnchorOnPad name="AnchorOnPadOrCoBot" marker="home"/>
                        </Sequence>
                    </Fallback>
                    <ForceSuccess name="SearchOnce">
                        <ReactiveSequence name="SearchWhileBatteryAndTimeOk">
                            <BatteryOk/>
                            <TimeOk/>
                            <Sequence name="FindTarget">
                                <ReactiveFallback name="SearchTarget">
                                    <MarkerVisible name="TargetVisible" marker="target"/>
                                    <ForceFailure name="FlyCoveragePlanUnfound">
                                        <FlyCoverage name="FlyCoveragePlan" points="{points}" offset_px="150.0"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <RetryUntilSuccessful name="RetryCentre" num_attempts="3">
                                    <Sequence name="AcquireTarget">
                                        <ReactiveFallback name="ReacquireTarget">
                                            <MarkerVisible name="TargetVisible" marker="target"/>
                                            <ForceFailure name="LookForTargetUnfound">
                                                <Sequence name="LookForTarget">
                                                    <GoToLastSighting name="BackToLastSighting" marker="target"/>
                                                    <FollowPattern name="LookAroundForTarget" pattern="expanding_square" step="0.3" legs="8"/>
                                                </Sequence>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <CentreOnMarker name="CentreOnTarget" marker="target" brake="true"/>
                                    </Sequence>
                                </RetryUntilSuccessful>
                                <LocateMarker name="LocateTarget" marker="target" area="{area}"/>
                                <Hover name="HoverOverTarget" duration="2.0" marker="target"/>
                            </Sequence>
                        </ReactiveSequence>
                    </ForceSuccess>
                    <Sequence name="ReturnHome">
                        <Fallback name="ReachHome">
                            <RetryUntilSuccessful name="RetryHome" num_attempts="3">
                                <Sequence name="FindAndCentreOnHome">
                                    <Fallback name="FindHome">
                                        <ReactiveFallback name="ReverseUntilHome">
                                            <MarkerVisible name="HomeVisible" marker="home"/>
                                            <ForceFailure name="ReverseTrajectoryUnfound">
                                                <ReverseTrajectory offset_px="100.0"/>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <ReactiveFallback name="SearchForHome">
                                            <MarkerVisible name="HomeVisible" marker="home"/>
                                            <ForceFailure name="LookForHomeUnfound">
                                                <FollowPattern name="LookForHome" pattern="expanding_square" step="0.3" legs="8"/>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                    </Fallback>
                                    <CentreOnMarker name="CentreOnHome" marker="home" threshold_px="30.0" hold_frames="15" brake="true" descend_to="0.45"/>
                                </Sequence>
                            </RetryUntilSuccessful>
                            <Sequence name="FindHomeFarther">
                                <ReactiveFallback name="SearchWiderForHome">
                                    <MarkerVisible name="HomeVisible" marker="home"/>
                                    <ForceFailure name="LookWiderUnfound">
                                        <Sequence name="LookWider">
                                            <ReverseTrajectory name="BackToStart"/>
                                            <FollowPattern name="LookWiderForHome" pattern="expanding_square" step="0.3" legs="12"/>
                                        </Sequence>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <RetryUntilSuccessful name="RetryCentreOnHome" num_attempts="3">
                                    <Sequence name="AcquireHome">
                                        <ReactiveFallback name="ReacquireHome">
                                            <MarkerVisible name="HomeVisible" marker="home"/>
                                            <ForceFailure name="LookAgainForHomeUnfound">
                                                <Sequence name="LookAgainForHome">
                                                    <GoToLastSighting name="BackToLastHomeSighting" marker="home"/>
                                                    <FollowPattern name="LookAroundForHome" pattern="expanding_square" step="0.3" legs="8"/>
                                                </Sequence>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <CentreOnMarker name="CentreOnHomeAfterWideSearch" marker="home" threshold_px="30.0" hold_frames="15" brake="true" descend_to="0.45"/>
                                    </Sequence>
                                </RetryUntilSuccessful>
                            </Sequence>
                        </Fallback>
                        <Land/>
                    </Sequence>
                    <CloseLoopOnPad name="CorrectForDrift" marker="target"/>
                    <EndArea marker="target"/>
                    <Fallback name="AreaDone">
                        <MarkerCentred name="TargetCentred" marker="target"/>
                        <AreaCovered name="FloorSeen" area="{area}"/>
                    </Fallback>
                </Sequence>
            </RetryUntilSuccessful>
        </ForceSuccess>
    </BehaviorTree>
    <TreeNodesModel>
        <Action ID="AnchorOnPad">
            <input_port name="marker" type="std::string" default="home">the pad on the CoBot (a marker name)</input_port>
            <input_port name="unseen" type="std::string" default="cobot_pose">pad not in view within 1 s: fail, or cobot_pose (anchor on the CoBot's pose)</input_port>
            <input_port name="heading" type="std::string" default="yaw">the flight's map heading: yaw (the drone's navdata yaw, paired with the CoBot's heading at the first anchor) or cobot (the CoBot's)</input_port>
            <description>Anchor this flight's visual odometry on the building map.</description>
        </Action>
        <Condition ID="AreaCovered">
            <input_port name="area" type="std::string">search area of the building map</input_port>
            <description>Has the area's free floor been seen to the coverage target?</description>
        </Condition>
        <Condition ID="BatteryFor">
            <input_port name="seconds" type="double">the flight's planned seconds</input_port>
            <description>Can the battery fly `seconds` more and keep the reserve?</description>
        </Condition>
        <Condition ID="BatteryOk">
            <input_port name="battery_low" type="bool" default="{@battery_low}">true when the battery is low (the supervisor's flag)</input_port>
            <description>Is the battery still good enough to go on searching?</description>
        </Condition>
        <Action ID="BeginArea">
            <input_port name="area" type="std::string">search area (a place on the CoBot's map)</input_port>
            <description>Open the record of a visit of a search area (result.json's `areas`).</description>
        </Action>
        <Action ID="CentreOnMarker">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <input_port name="threshold_px" type="double" default="50.0">success radius (px) around the centring point: the camera's principal point (config centre)</input_port>
            <input_port name="hold_frames" type="int" default="3">consecutive frames within the threshold</input_port>
            <input_port name="lost_timeout" type="double" default="2.0">seconds without the marker before failing</input_port>
            <input_port name="brake" type="bool" default="false">hover (the firmware brakes) while arriving too fast to stop over the marker; for a law without damping (kd 0, the paper's)</input_port>
            <input_port name="descend_to" type="double" default="0.0">also descend to this altitude (m) while centring; 0 = hold</input_port>
            <description>Fly over the named marker's centre by P control on its pixel error (paper eq. 1-4).</description>
        </Action>
        <Action ID="ChargeBattery">
            <input_port name="to_pct" type="double" default="95.0">battery percent to charge to</input_port>
            <description>Charge the landed drone on the CoBot's dock.</description>
        </Action>
        <Action ID="CloseLoopOnPad">
            <input_port name="marker" type="std::string" default="target">the located marker to correct</input_port>
            <description>Close the flight's loop on the pad: correct what it put on the map for the odometry's drift.</description>
        </Action>
        <Action ID="CoBotNavigate">
            <input_port name="goal" type="std::string">place on the CoBot's map</input_port>
            <description>Drive the CoBot to a named place of its map, carrying the landed drone.</description>
        </Action>
        <Action ID="EndArea">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Close the record of the current area visit with its outcome.</description>
        </Action>
        <Action ID="FlyCoverage">
            <input_port name="points" type="std::string">map waypoints, 'x,y; x,y'</input_port>
            <input_port name="offset_px" type="double" default="150.0">the imagined marker's offset from the image centre</input_port>
            <description>Fly a coverage flight's map waypoints (PlanCoverage's points) by moving-target navigation on the visual odometry.</description>
        </Action>
        <Action ID="FollowPattern">
            <input_port name="pattern" type="std::string">registered pattern name</input_port>
            <input_port name="distance" type="double" default="0.0">forward: metres ahead</input_port>
            <input_port name="side" type="double" default="0.0">square: side in metres</input_port>
            <input_port name="width" type="double" default="0.0">lawnmower: width across the rows (m)</input_port>
            <input_port name="length" type="double" default="0.0">lawnmower: row length (m)</input_port>
            <input_port name="spacing" type="double" default="0.0">lawnmower: distance between rows (m)</input_port>
            <input_port name="step" type="double" default="0.0">expanding_square: first leg length (m)</input_port>
            <input_port name="legs" type="int" default="0">expanding_square: number of legs</input_port>
            <input_port name="turn" type="std::string" default="left">left (counter-clockwise) or right</input_port>
            <input_port name="points" type="std::string" default="">waypoints: 'x,y; x,y' body-frame metres from the start</input_port>
            <input_port name="offset_px" type="double" default="100.0">imagined marker's distance from the image centre</input_port>
            <input_port name="frame" type="std::string" default="takeoff">the legs' frame: takeoff (the take-off heading, whatever a leaf did to the yaw since) or heading (the heading when this flight starts)</input_port>
            <description>Fly a registered search pattern's legs one after another.</description>
        </Action>
        <Action ID="GoToLastSighting">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Fly back to where a marker was last seen, on visual odometry.</description>
        </Action>
        <Action ID="Hover">
            <input_port name="duration" type="double">seconds</input_port>
            <input_port name="marker" type="std::string" default="">hold over this marker while it is in view (optional)</input_port>
            <description>Hover for `duration` seconds of mission time, optionally holding over a marker.</description>
        </Action>
        <Action ID="Land">
            <description>Land on whatever is below.</description>
        </Action>
        <Action ID="LocateMarker">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <input_port name="area" type="std::string" default="">the search area, for the report</input_port>
            <description>Put the named marker on the building map.</description>
        </Action>
        <Condition ID="MarkerCentred">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Has the drone centred over the named marker in this mission?</description>
        </Condition>
        <Condition ID="MarkerVisible">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Is the named marker in this tick's frame?</description>
        </Condition>
        <Action ID="PlanCoverage">
            <input_port name="area" type="std::string">search area of the building map</input_port>
            <input_port name="altitude" type="double" default="1.0">flight altitude (m)</input_port>
            <input_port name="overlap" type="double" default="0.1">share of the sweep width neighbouring rows overlap by</input_port>
            <input_port name="offset_px" type="double" default="150.0">the imagined marker's offset the rows are flown at</input_port>
            <output_port name="stop" type="std::string">the CoBot's place to serve the area from</output_port>
            <output_port name="points" type="std::string">this flight's map waypoints, 'x,y; x,y'</output_port>
            <output_port name="flight_s" type="double">this flight's planned seconds</output_port>
            <output_port name="rows" type="int">rows this flight flies</output_port>
            <description>Plan the next coverage flight of an area (control.coverage).</description>
        </Action>
        <Action ID="ReverseTrajectory">
            <input_port name="include" type="std::string" default="all">all (legs and centring) or legs (imagined-target legs only, the paper's)</input_port>
            <input_port name="offset_px" type="double" default="100.0">odometry: the imagined marker toward the start at most this far out</input_port>
            <description>Fly back to where the trajectory started: the paper's way home (section 4.3).</description>
        </Action>
        <Action ID="SearchAreas">
            <input_port name="only" type="std::string" default="">the areas to search, 'a;b;c' (default: all of the map's)</input_port>
            <input_port name="order" type="std::string" default="route">route (nearest first, as the CoBot reaches them) or listed</input_port>
            <output_port name="areas" type="std::string">the areas in visiting order, 'a;b;c'</output_port>
            <description>Which areas the search visits, in what order.</description>
        </Action>
        <Action ID="TakeOff">
            <input_port name="altitude" type="double" default="1.0">metres above the surface below</input_port>
            <description>Take off and climb to `altitude` above what is below.</description>
        </Action>
        <Condition ID="TimeOk">
            <input_port name="time_low" type="bool" default="{@time_low}">true when the mission time left is the return reserve (the runner's flag)</input_port>
            <description>Is there still time to go on searching?</description>
        </Condition>
        <SubTree ID="SearchArea">
            <input_port name="area"/>
        </SubTree>
    </TreeNodesModel>
</root>
