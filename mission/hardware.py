"""Flying a real drone: the runner's backend on wall time, and the CoBot stand-in used
when no CoBot is connected (the drone starts on its pad wherever the operator put it).

`cosearch run --drone tello://HOST` builds one of these; the tree, the context and the
runner are the same as in the simulator."""

from __future__ import annotations

from robots.clock import WallClock
from robots.interfaces import CoBot, CoBotState, CoBotStatus, Drone, Pose2D
from robots.profiles import PlatformProfile


class FixedCoBot(CoBot):
    """A CoBot that is already wherever it is sent: `navigate_to` arrives at once.

    For flights without a CoBot link: the operator carries the drone (on its pad) to the
    search area, so CoBotNavigate succeeds immediately and the pad is the home marker."""

    def __init__(self) -> None:
        self._place: str | None = None
        self._state = CoBotState.IDLE

    def navigate_to(self, place: str) -> None:
        self._place = place
        self._state = CoBotState.ARRIVED

    def cancel(self) -> None:
        self._state = CoBotState.IDLE

    def read(self) -> CoBotStatus:
        return CoBotStatus(self._place, Pose2D(0.0, 0.0, 0.0), self._state)


class HardwareBackend:
    """A real drone as a runner backend: the mission clock is wall time and `advance`
    waits for the next camera frame period, so the tree ticks at the frame rate. A tick
    that overran its period is not made up for (the next one starts at once)."""

    live = True
    replayed = False

    def __init__(self, drone: Drone, cobot: CoBot | None, frame_rate: float,
                 clock: WallClock | None = None) -> None:
        if frame_rate <= 0:
            raise ValueError(f"frame_rate must be positive, got {frame_rate!r}")
        self.drone = drone
        self.cobot = cobot if cobot is not None else FixedCoBot()
        self.clock = clock if clock is not None else WallClock()
        self.period_ns = int(1e9 / frame_rate)
        self._next_ns: int | None = None

    def now_ns(self) -> int:
        return self.clock.now_ns()

    def advance(self) -> None:
        now = self.clock.now_ns()
        target = (self._next_ns if self._next_ns is not None else now) + self.period_ns
        if target < now:               # overran: start the next tick now, don't burst
            target = now
        self.clock.sleep_until(target)
        self._next_ns = target

    def truth(self):
        return None          # a real flight has no ground truth

    def landing(self):
        return None

    def marker_position(self, name: str) -> None:
        return None          # no ground truth

    def area_at(self, x: float, y: float) -> None:
        return None

    def floor_seen(self, truth, margin_m: float) -> None:
        return None          # coverage is the drone's own estimate only


# Which backend a --drone URL means, and the platform profile it flies with.
DRONE_SCHEMES: dict[str, tuple[str, str, str]] = {
    # scheme: (module with from_url(url, clock), profile, extra to install)
    "tello": ("robots.tello", "tello", "tello"),
    "ardrone2": ("robots.ardrone", "ardrone2", "ardrone"),
}


def drone_profile(url: str) -> str:
    """The platform profile of a --drone URL (`tello://...` -> tello)."""
    return DRONE_SCHEMES[_scheme(url)][1]


def open_drone(url: str, clock: WallClock, profile: PlatformProfile | None = None) -> Drone:
    """The (not yet connected) backend for a --drone URL, reading the wire by `profile`'s
    conventions (the URL's bundled profile by default); ValueError in one sentence."""
    import importlib

    module, _, extra = DRONE_SCHEMES[_scheme(url)]
    try:
        backend = importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"--drone {url}: the {extra} backend needs its extra: "
                         f"pip install 'cosearch[{extra}]' ({exc})") from None
    try:
        return backend.from_url(url, clock, profile=profile)
    except ValueError as exc:
        raise ValueError(f"--drone {url}: {str(exc).rstrip('.')}") from None


def _scheme(url: str) -> str:
    scheme, sep, _ = url.partition("://")
    if not sep or scheme not in DRONE_SCHEMES:
        raise ValueError(f"--drone {url}: expected {' or '.join(f'{s}://HOST' for s in DRONE_SCHEMES)}")
    return scheme
