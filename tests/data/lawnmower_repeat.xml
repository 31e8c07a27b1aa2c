<?xml version="1.0" encoding="UTF-8"?>
<!-- A lawnmower written by hand as a Repeat of FlyLegs (no pattern generator, no new
     Python): rows 2.6 m long, 0.5 m apart, two cycles; the way home is a SubTree. -->
<root BTCPP_format="4" main_tree_to_execute="HandLawnmower">
    <BehaviorTree ID="HandLawnmower">
        <Sequence>
            <CoBotNavigate goal="office"/>
            <TakeOff altitude="1.0"/>
            <ForceSuccess>
                <Sequence>
                    <ReactiveFallback>
                        <MarkerVisible marker="target"/>
                        <ForceFailure>
                            <Repeat num_cycles="2">
                                <Sequence>
                                    <FlyLeg direction="forward" distance="2.6"/>
                                    <FlyLeg direction="left" distance="0.5"/>
                                    <FlyLeg direction="back" distance="2.6"/>
                                    <FlyLeg direction="left" distance="0.5"/>
                                </Sequence>
                            </Repeat>
                        </ForceFailure>
                    </ReactiveFallback>
                    <RetryUntilSuccessful num_attempts="3">
                        <Sequence>
                            <ReactiveFallback>
                                <MarkerVisible marker="target"/>
                                <ForceFailure>
                                    <Sequence>
                                        <GoToLastSighting marker="target"/>
                                        <FollowPattern pattern="expanding_square" step="0.3" legs="8"/>
                                    </Sequence>
                                </ForceFailure>
                            </ReactiveFallback>
                            <CentreOnMarker marker="target"/>
                        </Sequence>
                    </RetryUntilSuccessful>
                    <Hover duration="2.0" marker="target"/>
                </Sequence>
            </ForceSuccess>
            <SubTree ID="ReturnHome" pad="home"/>
        </Sequence>
    </BehaviorTree>
    <BehaviorTree ID="ReturnHome">
        <Sequence>
            <RetryUntilSuccessful num_attempts="3">
                <Sequence>
                    <ReactiveFallback>
                        <MarkerVisible marker="{pad}"/>
                        <ForceFailure>
                            <ReverseTrajectory/>
                        </ForceFailure>
                    </ReactiveFallback>
                    <CentreOnMarker marker="{pad}" threshold_px="30" hold_frames="15" descend_to="0.45"/>
                </Sequence>
            </RetryUntilSuccessful>
            <Land/>
        </Sequence>
    </BehaviorTree>
</root>
