"""The worked example of docs/leaves.md: two leaves of your own.

`MarkerSteady` is a condition: has a marker stayed in view for some seconds of mission
time? `GoToAltitude` is an action: climb or descend to an altitude and hold it. Use them
from XML with `--leaves docs/examples/steady_leaves.py` (docs/examples/steady_search.xml
flies both)."""

from mission.api import MissionLeaf, Port, Status, VelocityCommand

CLIMB_GAIN_PER_M = 1.5        # normalised vz per metre of altitude error, as TakeOff's


class MarkerSteady(MissionLeaf):
    """Has the marker stayed in view for `seconds` of mission time?

    Ports: marker (a name from the mission config), seconds (default 0.5). SUCCESS once
    the marker has been detected in every frame for that long, FAILURE before that and
    whenever it is out of view (the count then starts again). A dropped frame keeps the
    previous answer."""

    KIND = "Condition"          # a condition never returns RUNNING; Groot2 shows it as one
    PORTS = (
        Port("marker", str, description="marker name from the mission config"),
        Port("seconds", float, 0.5, "how long the marker must stay in view", minimum=0.0, maximum=60.0),
    )

    def __init__(self, name: str | None = None, **ports) -> None:
        super().__init__(name, **ports)     # ports are checked here: a bad value fails on load
        # State kept across ticks lives here: a condition never runs, so py_trees calls
        # initialise() again on every tick.
        self._since: int | None = None      # mission time (ns) the marker came into view
        self._last = Status.FAILURE

    def update(self) -> Status:
        if self.observation.frame is None:  # a dropped frame is no evidence either way
            return self._last
        marker = self.port("marker")
        if self.detect(marker) is None:
            self._since = None
            self.feedback_message = f"{marker} not in view"
            self._last = Status.FAILURE
            return self._last
        if self._since is None:
            self._since = self.now()
        held_s = (self.now() - self._since) * 1e-9
        self._last = Status.SUCCESS if held_s >= self.port("seconds") else Status.FAILURE
        self.feedback_message = f"{marker} in view for {held_s:.2f} s"
        return self._last

    def searched_marker(self) -> str | None:
        # The runner's question: a mission that searched for this marker and never saw it
        # ends not_found (not succeeded).
        return self.raw_port("marker")


class GoToAltitude(MissionLeaf):
    """Climb or descend to `altitude` and hold it for `hold_frames` frames.

    Ports: altitude (m above the surface below), tolerance (m, default 0.05),
    hold_frames (default 5), timeout (s of mission time, default 10). RUNNING while
    moving, SUCCESS once within the tolerance for hold_frames frames in a row, FAILURE on
    the ground or after the timeout."""

    PORTS = (
        Port("altitude", float, description="metres above the surface below", minimum=0.2, maximum=10.0),
        Port("tolerance", float, 0.05, "metres either side of the altitude", minimum=0.01, maximum=1.0),
        Port("hold_frames", int, 5, "consecutive frames within the tolerance", minimum=1, maximum=1000),
        Port("timeout", float, 10.0, "seconds of mission time before failing", minimum=0.1, maximum=600.0),
    )

    def initialise(self) -> None:
        # Called on the first tick of each run (the node was not RUNNING): state for this
        # run starts here and is kept while update() returns RUNNING.
        self._start = self.now()
        self._inside = 0

    def update(self) -> Status:
        if self.grounded():                 # sets the reason as feedback
            return Status.FAILURE
        if (self.now() - self._start) * 1e-9 > self.port("timeout"):
            self.feedback_message = f"not at {self.port('altitude'):.2f} m after {self.port('timeout'):g} s"
            return Status.FAILURE
        error = self.port("altitude") - self.observation.navdata.altitude_m
        self._inside = self._inside + 1 if abs(error) <= self.port("tolerance") else 0
        if self._inside >= self.port("hold_frames"):
            self.feedback_message = f"at {self.observation.navdata.altitude_m:.2f} m"
            return Status.SUCCESS           # no command: the next node (or the runner's hover) flies
        vz = max(-1.0, min(1.0, CLIMB_GAIN_PER_M * error))
        # record=False: a climb is not part of the path ReverseTrajectory flies back.
        self.command(VelocityCommand(vz=vz), record=False)
        self.feedback_message = f"{error:+.2f} m to go"
        return Status.RUNNING

    def halt(self) -> None:
        # A parent interrupted this leaf while it was RUNNING (a ReactiveSequence's
        # condition failed, a Timeout expired). Nothing to stop: the command was for one
        # tick only. Log it so the run's events say why the climb ended.
        self.log("climb interrupted")
