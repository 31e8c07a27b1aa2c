<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Sequence name="ScriptedSearch">
            <Script name="ChoosePattern" code="pattern := 'legs'; legs_flown := 0"/>
            <CoBotNavigate name="DriveToSearchArea" goal="office"/>
            <TakeOff altitude="1.0"/>
            <ForceSuccess name="SearchOnce">
                <ReactiveSequence name="SearchWhileBatteryOk">
                    <BatteryOk/>
                    <Sequence name="FindTarget">
                        <ReactiveFallback name="SearchTarget">
                            <MarkerVisible name="TargetVisible" marker="target"/>
                            <ForceFailure name="PatternByNameUnfound">
                                <Switch3 name="PatternByName" variable="{pattern}" case_1="square" case_2="lawnmower" case_3="legs">
                                    <FollowPattern name="SquarePattern" pattern="square" side="2.0"/>
                                    <FollowPattern name="LawnmowerPattern" pattern="lawnmower" width="1.6" length="2.4" spacing="0.4"/>
                                    <LoopString name="LegsAround" queue="forward;left;back;right" value="{direction}">
                                        <FlyLeg direction="{direction}" distance="2.0" _onSuccess="legs_flown += 1"/>
                                    </LoopString>
                                    <FollowPattern name="ExpandingSquarePattern" pattern="expanding_square" step="0.7" legs="10"/>
                                </Switch3>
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
        </Sequence>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="BatteryOk">
            <input_port name="battery_low" type="bool" default="{@battery_low}">true when the battery is low (the supervisor's flag)</input_port>
            <description>Is the battery still good enough to go on searching?</description>
        </Condition>
        <Action ID="CentreOnMarker">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <input_port name="threshold_px" type="double" default="50.0">success radius (px) around the centring point: the camera's principal point (config centre)</input_port>
            <input_port name="hold_frames" type="int" default="3">consecutive frames within the threshold</input_port>
            <input_port name="lost_timeout" type="double" default="2.0">seconds without the marker before failing</input_port>
            <input_port name="brake" type="bool" default="false">hover (the firmware brakes) while arriving too fast to stop over the marker; for a law without damping (kd 0, the paper's)</input_port>
            <input_port name="descend_to" type="double" default="0.0">also descend to this altitude (m) while centring; 0 = hold</input_port>
            <description>Fly over the named marker's centre by P control on its pixel error (paper eq. 1-4).</description>
        </Action>
        <Action ID="CoBotNavigate">
            <input_port name="goal" type="std::string">place on the CoBot's map</input_port>
            <description>Drive the CoBot to a named place of its map, carrying the landed drone.</description>
        </Action>
        <Action ID="FlyLeg">
            <input_port name="direction" type="std::string" default="forward">forward, back, left, right or an angle like 45deg</input_port>
            <input_port name="distance" type="double" default="0.0">metres along the leg (or set duration)</input_port>
            <input_port name="duration" type="double" default="0.0">seconds along the leg (or set distance)</input_port>
            <input_port name="offset_px" type="double" default="100.0">imagined marker's distance from the image centre</input_port>
            <input_port name="frame" type="std::string" default="takeoff">the legs' frame: takeoff (the take-off heading, whatever a leaf did to the yaw since) or heading (the heading when this flight starts)</input_port>
            <description>Fly one leg toward an imagined marker `offset_px` from the image centre.</description>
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
        <Condition ID="MarkerVisible">
            <input_port name="marker" type="std::string">marker name from the mission config</input_port>
            <description>Is the named marker in this tick's frame?</description>
        </Condition>
        <Action ID="ReverseTrajectory">
            <input_port name="include" type="std::string" default="all">all (legs and centring) or legs (imagined-target legs only, the paper's)</input_port>
            <input_port name="offset_px" type="double" default="100.0">odometry: the imagined marker toward the start at most this far out</input_port>
            <description>Fly back to where the trajectory started: the paper's way home (section 4.3).</description>
        </Action>
        <Action ID="TakeOff">
            <input_port name="altitude" type="double" default="1.0">metres above the surface below</input_port>
            <description>Take off and climb to `altitude` above what is below.</description>
        </Action>
    </TreeNodesModel>
</root>
