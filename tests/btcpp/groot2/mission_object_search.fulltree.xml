<root BTCPP_format="4">
    <BehaviorTree ID="MainTree" _fullpath="">
        <Fallback name="ObjectSearch" _uid="1">
            <Sequence name="SearchEveryArea" _uid="2">
                <SearchAreas name="AreasToSearch" _uid="3" areas="{areas}"/>
                <LoopString name="EachArea" _uid="4" queue="{areas}" if_empty="FAILURE" value="{area}">
                    <Sequence name="SearchNextArea" _uid="5">
                        <SubTree ID="SearchArea" _fullpath="SearchThisArea" _uid="6" area="{area}"/>
                        <Inverter name="NotFoundYet" _uid="85">
                            <MarkerCentred name="TargetCentredHere" _uid="86" marker="target"/>
                        </Inverter>
                    </Sequence>
                </LoopString>
            </Sequence>
            <MarkerCentred name="TargetFound" _uid="87" marker="target"/>
        </Fallback>
    </BehaviorTree>
    <BehaviorTree ID="SearchArea" _fullpath="SearchThisArea">
        <ForceSuccess name="SearchOneArea" _uid="7">
            <RetryUntilSuccessful name="FlyUntilCovered" _uid="8" num_attempts="4">
                <Sequence name="FlyOverArea" _uid="9">
                    <TimeOk name="TimeForAFlight" _uid="10"/>
                    <BeginArea name="BeginArea" _uid="11" area="{area}"/>
                    <PlanCoverage name="PlanFlight" _uid="12" area="{area}" altitude="1.0" overlap="0.1" offset_px="150.0" stop="{stop}" points="{points}" flight_s="{flight_s}" rows="{rows}"/>
                    <Fallback name="EnoughBattery" _uid="13">
                        <BatteryFor name="BatteryForFlight" _uid="14" seconds="{flight_s}"/>
                        <Sequence name="Recharge" _uid="15">
                            <CoBotNavigate name="DriveToDock" _uid="16" goal="dock"/>
                            <ChargeBattery name="ChargeBattery" _uid="17" to_pct="95.0"/>
                        </Sequence>
                    </Fallback>
                    <CoBotNavigate name="DriveToArea" _uid="18" goal="{stop}"/>
                    <TakeOff name="TakeOff" _uid="19" altitude="1.0"/>
                    <Fallback name="AnchorOnMap" _uid="20">
                        <AnchorOnPad name="AnchorOnPad" _uid="21" marker="home" unseen="fail"/>
                        <Sequence name="FindPadThenAnchor" _uid="22">
                            <ForceSuccess name="LookForPadOnce" _uid="23">
                                <ReactiveFallback name="SearchForPad" _uid="24">
                                    <MarkerVisible name="HomeVisible" _uid="25" marker="home"/>
                                    <ForceFailure name="LookForPadUnfound" _uid="26">
                                        <FollowPattern name="LookForPad" _uid="27" pattern="expanding_square" step="0.3" legs="8"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                            </ForceSuccess>
                            <AnchorOnPad name="AnchorOnPadOrCoBot" _uid="28" marker="home"/>
                        </Sequence>
                    </Fallback>
                    <ForceSuccess name="SearchOnce" _uid="29">
                        <ReactiveSequence name="SearchWhileBatteryAndTimeOk" _uid="30">
                            <BatteryOk name="BatteryOk" _uid="31"/>
                            <TimeOk name="TimeOk" _uid="32"/>
                            <Sequence name="FindTarget" _uid="33">
                                <ReactiveFallback name="SearchTarget" _uid="34">
                                    <MarkerVisible name="TargetVisible" _uid="35" marker="target"/>
                                    <ForceFailure name="FlyCoveragePlanUnfound" _uid="36">
                                        <FlyCoverage name="FlyCoveragePlan" _uid="37" points="{points}" offset_px="150.0"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <RetryUntilSuccessful name="RetryCentre" _uid="38" num_attempts="3">
                                    <Sequence name="AcquireTarget" _uid="39">
                                        <ReactiveFallback name="ReacquireTarget" _uid="40">
                                            <MarkerVisible name="TargetVisible" _uid="41" marker="target"/>
                                            <ForceFailure name="LookForTargetUnfound" _uid="42">
                                                <Sequence name="LookForTarget" _uid="43">
                                                    <GoToLastSighting name="BackToLastSighting" _uid="44" marker="target"/>
                                                    <FollowPattern name="LookAroundForTarget" _uid="45" pattern="expanding_square" step="0.3" legs="8"/>
                                                </Sequence>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <CentreOnMarker name="CentreOnTarget" _uid="46" marker="target"/>
                                    </Sequence>
                                </RetryUntilSuccessful>
                                <LocateMarker name="LocateTarget" _uid="47" marker="target" area="{area}"/>
                                <Hover name="HoverOverTarget" _uid="48" duration="2.0" marker="target"/>
                            </Sequence>
                        </ReactiveSequence>
                    </ForceSuccess>
                    <Sequence name="ReturnHome" _uid="49">
                        <Fallback name="ReachHome" _uid="50">
                            <RetryUntilSuccessful name="RetryHome" _uid="51" num_attempts="3">
                                <Sequence name="FindAndCentreOnHome" _uid="52">
                                    <Fallback name="FindHome" _uid="53">
                                        <ReactiveFallback name="ReverseUntilHome" _uid="54">
                                            <MarkerVisible name="HomeVisible" _uid="55" marker="home"/>
                                            <ForceFailure name="ReverseTrajectoryUnfound" _uid="56">
                                                <ReverseTrajectory name="ReverseTrajectory" _uid="57" offset_px="100.0"/>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <ReactiveFallback name="SearchForHome" _uid="58">
                                            <MarkerVisible name="HomeVisible" _uid="59" marker="home"/>
                                            <ForceFailure name="LookForHomeUnfound" _uid="60">
                                                <FollowPattern name="LookForHome" _uid="61" pattern="expanding_square" step="0.3" legs="8"/>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                    </Fallback>
                                    <CentreOnMarker name="CentreOnHome" _uid="62" marker="home" threshold_px="12.0" hold_frames="8" descend_to="0.0"/>
                                </Sequence>
                            </RetryUntilSuccessful>
                            <Sequence name="FindHomeFarther" _uid="63">
                                <ReactiveFallback name="SearchWiderForHome" _uid="64">
                                    <MarkerVisible name="HomeVisible" _uid="65" marker="home"/>
                                    <ForceFailure name="LookWiderUnfound" _uid="66">
                                        <Sequence name="LookWider" _uid="67">
                                            <ReverseTrajectory name="BackToStart" _uid="68"/>
                                            <FollowPattern name="LookWiderForHome" _uid="69" pattern="expanding_square" step="0.3" legs="12"/>
                                        </Sequence>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <RetryUntilSuccessful name="RetryCentreOnHome" _uid="70" num_attempts="3">
                                    <Sequence name="AcquireHome" _uid="71">
                                        <ReactiveFallback name="ReacquireHome" _uid="72">
                                            <MarkerVisible name="HomeVisible" _uid="73" marker="home"/>
                                            <ForceFailure name="LookAgainForHomeUnfound" _uid="74">
                                                <Sequence name="LookAgainForHome" _uid="75">
                                                    <GoToLastSighting name="BackToLastHomeSighting" _uid="76" marker="home"/>
                                                    <FollowPattern name="LookAroundForHome" _uid="77" pattern="expanding_square" step="0.3" legs="8"/>
                                                </Sequence>
                                            </ForceFailure>
                                        </ReactiveFallback>
                                        <CentreOnMarker name="CentreOnHomeAfterWideSearch" _uid="78" marker="home" threshold_px="12.0" hold_frames="8" descend_to="0.0"/>
                                    </Sequence>
                                </RetryUntilSuccessful>
                            </Sequence>
                        </Fallback>
                        <Land name="Land" _uid="79"/>
                    </Sequence>
                    <CloseLoopOnPad name="CorrectForDrift" _uid="80" marker="target"/>
                    <EndArea name="EndArea" _uid="81" marker="target"/>
                    <Fallback name="AreaDone" _uid="82">
                        <MarkerCentred name="TargetCentred" _uid="83" marker="target"/>
                        <AreaCovered name="FloorSeen" _uid="84" area="{area}"/>
                    </Fallback>
                </Sequence>
            </RetryUntilSuccessful>
        </ForceSuccess>
    </BehaviorTree>
    <TreeNodesModel>
        <Action ID="AlwaysFailure"/>
        <Action ID="AlwaysSuccess"/>
        <Action ID="AnchorOnPad">
            <input_port name="unseen" type="std::string"/>
            <input_port name="marker" type="std::string"/>
        </Action>
        <Condition ID="AreaCovered">
            <input_port name="area" type="std::string"/>
        </Condition>
        <Control ID="AsyncFallback"/>
        <Control ID="AsyncSequence"/>
        <Condition ID="BatteryFor">
            <input_port name="seconds" type="std::string"/>
        </Condition>
        <Condition ID="BatteryOk">
            <input_port name="battery_low" type="std::string"/>
        </Condition>
        <Action ID="BeginArea">
            <input_port name="area" type="std::string"/>
        </Action>
        <Action ID="CentreOnMarker">
            <input_port name="lost_timeout" type="std::string"/>
            <input_port name="descend_to" type="std::string"/>
            <input_port name="hold_frames" type="std::string"/>
            <input_port name="threshold_px" type="std::string"/>
            <input_port name="marker" type="std::string"/>
        </Action>
        <Action ID="ChargeBattery">
            <input_port name="to_pct" type="std::string"/>
        </Action>
        <Action ID="CloseLoopOnPad">
            <input_port name="marker" type="std::string"/>
        </Action>
        <Action ID="CoBotNavigate">
            <input_port name="goal" type="std::string"/>
        </Action>
        <Decorator ID="Delay">
            <input_port name="delay_msec" type="unsigned int">Tick the child after a few milliseconds</input_port>
        </Decorator>
        <Action ID="EndArea">
            <input_port name="marker" type="std::string"/>
        </Action>
        <Control ID="Fallback"/>
        <Action ID="FlyCoverage">
            <input_port name="offset_px" type="std::string"/>
            <input_port name="points" type="std::string"/>
        </Action>
        <Action ID="FollowPattern">
            <input_port name="frame" type="std::string"/>
            <input_port name="offset_px" type="std::string"/>
            <input_port name="legs" type="std::string"/>
            <input_port name="step" type="std::string"/>
            <input_port name="length" type="std::string"/>
            <input_port name="turn" type="std::string"/>
            <input_port name="spacing" type="std::string"/>
            <input_port name="width" type="std::string"/>
            <input_port name="points" type="std::string"/>
            <input_port name="side" type="std::string"/>
            <input_port name="distance" type="std::string"/>
            <input_port name="pattern" type="std::string"/>
        </Action>
        <Decorator ID="ForceFailure"/>
        <Decorator ID="ForceSuccess"/>
        <Action ID="GoToLastSighting">
            <input_port name="marker" type="std::string"/>
        </Action>
        <Action ID="Hover">
            <input_port name="marker" type="std::string"/>
            <input_port name="duration" type="std::string"/>
        </Action>
        <Control ID="IfThenElse"/>
        <Decorator ID="Inverter"/>
        <Decorator ID="KeepRunningUntilFailure"/>
        <Action ID="Land"/>
        <Action ID="LocateMarker">
            <input_port name="area" type="std::string"/>
            <input_port name="marker" type="std::string"/>
        </Action>
        <Decorator ID="LoopBool">
            <output_port name="value" type="bool"/>
            <input_port name="if_empty" type="BT::NodeStatus" default="SUCCESS">Status to return if queue is empty: SUCCESS, FAILURE, SKIPPED</input_port>
            <inout_port name="queue" type="BT::AnyTypeAllowed"/>
        </Decorator>
        <Decorator ID="LoopDouble">
            <output_port name="value" type="double"/>
            <input_port name="if_empty" type="BT::NodeStatus" default="SUCCESS">Status to return if queue is empty: SUCCESS, FAILURE, SKIPPED</input_port>
            <inout_port name="queue" type="BT::AnyTypeAllowed"/>
        </Decorator>
        <Decorator ID="LoopInt">
            <output_port name="value" type="int"/>
            <input_port name="if_empty" type="BT::NodeStatus" default="SUCCESS">Status to return if queue is empty: SUCCESS, FAILURE, SKIPPED</input_port>
            <inout_port name="queue" type="BT::AnyTypeAllowed"/>
        </Decorator>
        <Decorator ID="LoopString">
            <output_port name="value" type="std::string"/>
            <input_port name="if_empty" type="BT::NodeStatus" default="SUCCESS">Status to return if queue is empty: SUCCESS, FAILURE, SKIPPED</input_port>
            <inout_port name="queue" type="BT::AnyTypeAllowed"/>
        </Decorator>
        <Condition ID="MarkerCentred">
            <input_port name="marker" type="std::string"/>
        </Condition>
        <Condition ID="MarkerVisible">
            <input_port name="marker" type="std::string"/>
        </Condition>
        <Control ID="Parallel">
            <input_port name="failure_count" type="int" default="1">number of children that need to fail to trigger a FAILURE</input_port>
            <input_port name="success_count" type="int" default="-1">number of children that need to succeed to trigger a SUCCESS</input_port>
        </Control>
        <Control ID="ParallelAll">
            <input_port name="max_failures" type="int" default="1">If the number of children returning FAILURE exceeds this value, ParallelAll returns FAILURE</input_port>
        </Control>
        <Action ID="PlanCoverage">
            <output_port name="rows" type="std::string"/>
            <output_port name="flight_s" type="std::string"/>
            <output_port name="points" type="std::string"/>
            <output_port name="stop" type="std::string"/>
            <input_port name="offset_px" type="std::string"/>
            <input_port name="overlap" type="std::string"/>
            <input_port name="altitude" type="std::string"/>
            <input_port name="area" type="std::string"/>
        </Action>
        <Decorator ID="Precondition">
            <input_port name="else" type="BT::NodeStatus" default="FAILURE">Return status if condition is false</input_port>
            <input_port name="if" type="std::string"/>
        </Decorator>
        <Control ID="ReactiveFallback"/>
        <Control ID="ReactiveSequence"/>
        <Decorator ID="Repeat">
            <input_port name="num_cycles" type="int">Repeat a successful child up to N times. Use -1 to create an infinite loop.</input_port>
        </Decorator>
        <Decorator ID="RetryUntilSuccessful">
            <input_port name="num_attempts" type="int">Execute again a failing child up to N times. Use -1 to create an infinite loop.</input_port>
        </Decorator>
        <Action ID="ReverseTrajectory">
            <input_port name="offset_px" type="std::string"/>
            <input_port name="include" type="std::string"/>
        </Action>
        <Decorator ID="RunOnce">
            <input_port name="then_skip" type="bool" default="true">If true, skip after the first execution, otherwise return the same NodeStatus returned once by the child.</input_port>
        </Decorator>
        <Action ID="Script">
            <input_port name="code" type="std::string">Piece of code that can be parsed</input_port>
        </Action>
        <Condition ID="ScriptCondition">
            <input_port name="code" type="BT::AnyTypeAllowed">Piece of code that can be parsed. Must return false or true</input_port>
        </Condition>
        <Action ID="SearchAreas">
            <output_port name="areas" type="std::string"/>
            <input_port name="order" type="std::string"/>
            <input_port name="only" type="std::string"/>
        </Action>
        <Control ID="Sequence"/>
        <Control ID="SequenceWithMemory"/>
        <Action ID="SetBlackboard">
            <inout_port name="output_key" type="BT::AnyTypeAllowed">Name of the blackboard entry where the value should be written</inout_port>
            <input_port name="value" type="BT::AnyTypeAllowed">Value to be written into the output_key</input_port>
        </Action>
        <Decorator ID="SkipUnlessUpdated">
            <input_port name="entry" type="BT::Any">Entry to check</input_port>
        </Decorator>
        <Action ID="Sleep">
            <input_port name="msec" type="unsigned int"/>
        </Action>
        <SubTree ID="SubTree">
            <input_port name="_autoremap" type="bool" default="false">If true, all the ports with the same name will be remapped</input_port>
        </SubTree>
        <Control ID="Switch2">
            <input_port name="case_2" type="std::string"/>
            <input_port name="case_1" type="std::string"/>
            <input_port name="variable" type="std::string"/>
        </Control>
        <Control ID="Switch3">
            <input_port name="case_3" type="std::string"/>
            <input_port name="case_2" type="std::string"/>
            <input_port name="case_1" type="std::string"/>
            <input_port name="variable" type="std::string"/>
        </Control>
        <Control ID="Switch4">
            <input_port name="case_4" type="std::string"/>
            <input_port name="case_3" type="std::string"/>
            <input_port name="case_2" type="std::string"/>
            <input_port name="case_1" type="std::string"/>
            <input_port name="variable" type="std::string"/>
        </Control>
        <Control ID="Switch5">
            <input_port name="case_5" type="std::string"/>
            <input_port name="case_4" type="std::string"/>
            <input_port name="case_3" type="std::string"/>
            <input_port name="case_2" type="std::string"/>
            <input_port name="case_1" type="std::string"/>
            <input_port name="variable" type="std::string"/>
        </Control>
        <Control ID="Switch6">
            <input_port name="case_5" type="std::string"/>
            <input_port name="case_4" type="std::string"/>
            <input_port name="case_6" type="std::string"/>
            <input_port name="case_3" type="std::string"/>
            <input_port name="case_2" type="std::string"/>
            <input_port name="case_1" type="std::string"/>
            <input_port name="variable" type="std::string"/>
        </Control>
        <Action ID="TakeOff">
            <input_port name="altitude" type="std::string"/>
        </Action>
        <Condition ID="TimeOk">
            <input_port name="time_low" type="std::string"/>
        </Condition>
        <Decorator ID="Timeout">
            <input_port name="msec" type="unsigned int">After a certain amount of time, halt() the child if it is still running.</input_port>
        </Decorator>
        <Control ID="TryCatch">
            <input_port name="catch_on_halt" type="bool" default="false">If true, execute the catch child when the node is halted during the try-block</input_port>
        </Control>
        <Action ID="UnsetBlackboard">
            <input_port name="key" type="std::string">Key of the entry to remove</input_port>
        </Action>
        <Decorator ID="WaitValueUpdate">
            <input_port name="entry" type="BT::Any">Entry to check</input_port>
        </Decorator>
        <Action ID="WasEntryUpdated">
            <input_port name="entry" type="BT::Any">Entry to check</input_port>
        </Action>
        <Control ID="WhileDoElse"/>
    </TreeNodesModel>
</root>
