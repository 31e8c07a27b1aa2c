<root BTCPP_format="4">
    <BehaviorTree ID="MainTree" _fullpath="">
        <Sequence name="CoBotSearch" _uid="1">
            <CoBotNavigate name="DriveToSearchArea" _uid="2" goal="office"/>
            <TakeOff name="TakeOff" _uid="3" altitude="1.0"/>
            <ForceSuccess name="SearchOnce" _uid="4">
                <ReactiveSequence name="SearchWhileBatteryOk" _uid="5">
                    <BatteryOk name="BatteryOk" _uid="6"/>
                    <Sequence name="FindTarget" _uid="7">
                        <ReactiveFallback name="SearchTarget" _uid="8">
                            <MarkerVisible name="TargetVisible" _uid="9" marker="target"/>
                            <ForceFailure name="ForwardLegUnfound" _uid="10">
                                <FlyLeg name="ForwardLeg" _uid="11" direction="forward" distance="3.0"/>
                            </ForceFailure>
                        </ReactiveFallback>
                        <RetryUntilSuccessful name="RetryCentre" _uid="12" num_attempts="3">
                            <Sequence name="AcquireTarget" _uid="13">
                                <ReactiveFallback name="ReacquireTarget" _uid="14">
                                    <MarkerVisible name="TargetVisible" _uid="15" marker="target"/>
                                    <ForceFailure name="LookForTargetUnfound" _uid="16">
                                        <Sequence name="LookForTarget" _uid="17">
                                            <GoToLastSighting name="BackToLastSighting" _uid="18" marker="target"/>
                                            <FollowPattern name="LookAroundForTarget" _uid="19" pattern="expanding_square" step="0.3" legs="8"/>
                                        </Sequence>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <CentreOnMarker name="CentreOnTarget" _uid="20" marker="target"/>
                            </Sequence>
                        </RetryUntilSuccessful>
                        <Hover name="HoverOverTarget" _uid="21" duration="2.0" marker="target"/>
                    </Sequence>
                </ReactiveSequence>
            </ForceSuccess>
            <Sequence name="ReturnHome" _uid="22">
                <Fallback name="ReachHome" _uid="23">
                    <RetryUntilSuccessful name="RetryHome" _uid="24" num_attempts="3">
                        <Sequence name="FindAndCentreOnHome" _uid="25">
                            <Fallback name="FindHome" _uid="26">
                                <ReactiveFallback name="ReverseUntilHome" _uid="27">
                                    <MarkerVisible name="HomeVisible" _uid="28" marker="home"/>
                                    <ForceFailure name="ReverseTrajectoryUnfound" _uid="29">
                                        <ReverseTrajectory name="ReverseTrajectory" _uid="30" offset_px="100.0"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <ReactiveFallback name="SearchForHome" _uid="31">
                                    <MarkerVisible name="HomeVisible" _uid="32" marker="home"/>
                                    <ForceFailure name="LookForHomeUnfound" _uid="33">
                                        <FollowPattern name="LookForHome" _uid="34" pattern="expanding_square" step="0.3" legs="8"/>
                                    </ForceFailure>
                                </ReactiveFallback>
                            </Fallback>
                            <CentreOnMarker name="CentreOnHome" _uid="35" marker="home" threshold_px="12.0" hold_frames="8" descend_to="0.0"/>
                        </Sequence>
                    </RetryUntilSuccessful>
                    <Sequence name="FindHomeFarther" _uid="36">
                        <ReactiveFallback name="SearchWiderForHome" _uid="37">
                            <MarkerVisible name="HomeVisible" _uid="38" marker="home"/>
                            <ForceFailure name="LookWiderUnfound" _uid="39">
                                <Sequence name="LookWider" _uid="40">
                                    <ReverseTrajectory name="BackToStart" _uid="41"/>
                                    <FollowPattern name="LookWiderForHome" _uid="42" pattern="expanding_square" step="0.3" legs="12"/>
                                </Sequence>
                            </ForceFailure>
                        </ReactiveFallback>
                        <RetryUntilSuccessful name="RetryCentreOnHome" _uid="43" num_attempts="3">
                            <Sequence name="AcquireHome" _uid="44">
                                <ReactiveFallback name="ReacquireHome" _uid="45">
                                    <MarkerVisible name="HomeVisible" _uid="46" marker="home"/>
                                    <ForceFailure name="LookAgainForHomeUnfound" _uid="47">
                                        <Sequence name="LookAgainForHome" _uid="48">
                                            <GoToLastSighting name="BackToLastHomeSighting" _uid="49" marker="home"/>
                                            <FollowPattern name="LookAroundForHome" _uid="50" pattern="expanding_square" step="0.3" legs="8"/>
                                        </Sequence>
                                    </ForceFailure>
                                </ReactiveFallback>
                                <CentreOnMarker name="CentreOnHomeAfterWideSearch" _uid="51" marker="home" threshold_px="12.0" hold_frames="8" descend_to="0.0"/>
                            </Sequence>
                        </RetryUntilSuccessful>
                    </Sequence>
                </Fallback>
                <Land name="Land" _uid="52"/>
            </Sequence>
        </Sequence>
    </BehaviorTree>
    <TreeNodesModel>
        <Action ID="AlwaysFailure"/>
        <Action ID="AlwaysSuccess"/>
        <Control ID="AsyncFallback"/>
        <Control ID="AsyncSequence"/>
        <Condition ID="BatteryOk">
            <input_port name="battery_low" type="std::string"/>
        </Condition>
        <Action ID="CentreOnMarker">
            <input_port name="lost_timeout" type="std::string"/>
            <input_port name="descend_to" type="std::string"/>
            <input_port name="hold_frames" type="std::string"/>
            <input_port name="threshold_px" type="std::string"/>
            <input_port name="marker" type="std::string"/>
        </Action>
        <Action ID="CoBotNavigate">
            <input_port name="goal" type="std::string"/>
        </Action>
        <Decorator ID="Delay">
            <input_port name="delay_msec" type="unsigned int">Tick the child after a few milliseconds</input_port>
        </Decorator>
        <Control ID="Fallback"/>
        <Action ID="FlyLeg">
            <input_port name="frame" type="std::string"/>
            <input_port name="offset_px" type="std::string"/>
            <input_port name="duration" type="std::string"/>
            <input_port name="distance" type="std::string"/>
            <input_port name="direction" type="std::string"/>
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
