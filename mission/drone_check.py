"""`cosearch drone check URL [--fly]`: what a user runs before the first mission on a real
drone.

Without --fly it connects, prints what the drone says about itself (firmware or SDK
version, battery, link quality), watches navdata and video for a few seconds (rates,
dropped frames, malformed packets, decode errors) and saves one bottom-camera frame as a
PNG. With --fly it also takes off, hovers, flies about 0.3 m forward and back under the
profile's conventions and lands, then compares the commanded direction with the navdata
velocity and attitude and with the bottom camera's image motion (phase correlation), and
names the profile setting to flip when one disagrees. Exit 0 only when all is well, 1 with
one sentence per problem, 2 for bad arguments.

Expected image motion: the interface's picture is image-up = forward, so flying forward
moves the floor toward the bottom of the picture.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from control.command import VelocityCommand
from robots.interfaces import Drone, FlightState
from robots.profiles import PlatformProfile
from mission.hardware import drone_profile, open_drone
from robots.clock import WallClock
from robots.profiles import load_profile

LEG_COMMAND = 0.15            # normalised tilt of the check's legs: ~2-3 deg on both platforms
MIN_BATTERY_PCT = 20.0        # below this the link check reports a problem
MIN_FLY_BATTERY_PCT = 30.0    # below this --fly does not take off
MIN_NAVDATA_HZ = 5.0          # Tello state 10 Hz, AR.Drone navdata_demo 15 Hz
MIN_VIDEO_SHARE = 0.5         # of the profile's frame rate: fewer frames than this is a problem
MAX_DECODE_ERROR_SHARE = 0.2  # of the frames received
MIN_FLOW_PX = 10.0            # total image motion over a leg that counts as motion
MIN_SPEED_MPS = 0.03          # navdata speed that counts as motion
MIN_TILT_RAD = math.radians(0.5)
TICK_S = 1 / 30


@dataclass
class CheckReport:
    """What the check found: `lines` to print, `problems` one sentence each."""
    lines: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


# The link ------------------------------------------------------------------------------
def check_link(drone: Drone, profile: PlatformProfile, seconds: float, png: Path | None,
               report: CheckReport) -> np.ndarray | None:
    """Watch a connected drone for `seconds`; returns the last frame (saved to `png`)."""
    start = drone.report()
    battery = drone.read().navdata.battery_pct
    report.lines += [f"firmware: {start.firmware or 'not reported'}",
                     f"link: {start.link_quality or 'not reported'}",
                     f"battery: {battery:.0f} %"]
    if battery < MIN_BATTERY_PCT:
        report.problems.append(f"the battery is at {battery:.0f} %: charge it before flying.")
    frames, last, longest_gap = 0, None, 0.0
    begin = time.monotonic()
    while time.monotonic() - begin < seconds:
        observation = drone.read()
        if observation.frame is not None:
            frames, last = frames + 1, observation.frame
        longest_gap = max(longest_gap, drone.link().navdata_age_s)
        time.sleep(TICK_S / 2)
    elapsed = time.monotonic() - begin
    end = drone.report()
    nav_hz = (end.navdata_packets - start.navdata_packets) / elapsed
    rejected = end.navdata_rejected - start.navdata_rejected
    errors = end.decode_errors - start.decode_errors
    rate = profile.camera.frame_rate
    dropped = max(0, round(rate * elapsed) - frames)
    report.lines += [f"navdata: {nav_hz:.1f} packets/s over {elapsed:.1f} s, {rejected} malformed, "
                     f"longest gap {longest_gap:.2f} s",
                     f"video: {frames / elapsed:.1f} frames/s (the profile says {rate:g}), {dropped} dropped, "
                     f"{errors} decode errors"]
    if nav_hz < MIN_NAVDATA_HZ:
        report.problems.append(f"navdata arrives at {nav_hz:.1f} packets/s, expected at least "
                               f"{MIN_NAVDATA_HZ:g}: check the Wi-Fi link and that nothing else is connected.")
    if rejected:
        report.problems.append(f"{rejected} navdata packets were malformed: the firmware speaks a dialect "
                               f"this backend does not read (see the log for the first one).")
    if frames < MIN_VIDEO_SHARE * rate * elapsed:
        report.problems.append(f"video arrives at {frames / elapsed:.1f} frames/s with {dropped} dropped, "
                               f"expected about {rate:g}: move closer to the drone or away from other Wi-Fi.")
    if errors > MAX_DECODE_ERROR_SHARE * max(frames, 1):
        report.problems.append(f"{errors} video packets did not decode: the stream is damaged on the way.")
    if last is None:
        report.problems.append("no bottom-camera frame arrived during the check.")
        return None
    if float(np.std(last)) < 2.0:
        report.problems.append("the bottom-camera picture is one flat colour: is the lens covered, or the "
                               "stream still the front camera?")
    if png is not None:
        if cv2.imwrite(str(png), last):
            report.lines.append(f"bottom camera frame: {png} ({last.shape[1]}x{last.shape[0]})")
        else:
            report.problems.append(f"could not write the bottom-camera frame to {png}.")
    return last


# The flight ----------------------------------------------------------------------------
@dataclass
class Leg:
    """What one leg measured: navdata velocity integrated (m, FLU forward/left), the mean
    FLU pitch while accelerating (rad) and the floor's total image motion (px, x right,
    y down)."""
    forward_m: float = 0.0
    left_m: float = 0.0
    pitch_rad: float = 0.0
    flow_px: tuple[float, float] = (0.0, 0.0)


def leg_seconds(profile: PlatformProfile, distance_m: float) -> float:
    """How long to hold LEG_COMMAND so the profile's dynamics fly `distance_m` including
    the hover-mode braking after it: 0.5 a t^2 + a t tau = d."""
    dyn = profile.dynamics
    a = dyn.velocity_drag_per_s * dyn.steady_speed_mps(LEG_COMMAND)
    tau = dyn.hover_tau_s
    t = (-a * tau + math.sqrt((a * tau) ** 2 + 2 * a * distance_m)) / a
    return min(3.0, max(0.3, t))


def _grey(frame: np.ndarray) -> np.ndarray:
    small = cv2.resize(frame, (frame.shape[1] // 2, frame.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32)


def fly_leg(drone: Drone, command: VelocityCommand, hold_s: float, settle_s: float) -> Leg:
    """Hold `command` for hold_s, then hover for settle_s, measuring all the while."""
    leg = Leg()
    prev, flow = None, np.zeros(2)
    window = None
    pitches: list[float] = []
    begin = last = time.monotonic()
    while (now := time.monotonic()) - begin < hold_s + settle_s:
        holding = now - begin < hold_s
        drone.send(command if holding else VelocityCommand.hover())
        observation = drone.read()
        nav = observation.navdata
        dt, last = now - last, now
        if nav.velocity is not None:
            leg.forward_m += nav.velocity[0] * dt
            leg.left_m += nav.velocity[1] * dt
        if holding and now - begin < hold_s / 2 and nav.attitude is not None:
            pitches.append(nav.attitude[1])
        if observation.frame is not None:
            grey = _grey(observation.frame)
            if window is None:
                window = cv2.createHanningWindow(grey.shape[::-1], cv2.CV_32F)
            if prev is not None:
                (dx, dy), response = cv2.phaseCorrelate(prev, grey, window)
                if response > 0.05:
                    flow += (dx * 2, dy * 2)            # back to full-size pixels
            prev = grey
        time.sleep(max(0.0, TICK_S - (time.monotonic() - now)))
    leg.pitch_rad = float(np.mean(pitches)) if pitches else 0.0
    leg.flow_px = (float(flow[0]), float(flow[1]))
    return leg


def _wait_state(drone: Drone, state: FlightState, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if drone.read().navdata.state == state:
            return True
        drone.send(VelocityCommand.hover())
        time.sleep(TICK_S)
    return False


def check_flight(drone: Drone, profile: PlatformProfile, source: str, distance_m: float,
                 report: CheckReport) -> None:
    """Take off, fly `distance_m` forward and back, land, and judge the conventions."""
    battery = drone.read().navdata.battery_pct
    if battery < MIN_FLY_BATTERY_PCT:
        report.problems.append(f"not flying: the battery is at {battery:.0f} %, the check needs "
                               f"{MIN_FLY_BATTERY_PCT:.0f} %.")
        return
    hold = leg_seconds(profile, distance_m)
    drone.takeoff()
    try:
        if not _wait_state(drone, FlightState.FLYING, 20.0):
            report.problems.append("the drone did not report flying within 20 s of the take-off command.")
            return
        fly_leg(drone, VelocityCommand.hover(), 0.0, 1.5)
        forward = fly_leg(drone, VelocityCommand(vx=LEG_COMMAND), hold, 1.5)
        back = fly_leg(drone, VelocityCommand(vx=-LEG_COMMAND), hold, 1.5)
    finally:
        drone.land()
        landed = _wait_state(drone, FlightState.LANDED, 20.0)
    report.lines.append(
        f"flight: {distance_m:g} m forward and back at {LEG_COMMAND:g} tilt ({hold:.2f} s each way); "
        f"navdata says {forward.forward_m:+.2f} m forward / {forward.left_m:+.2f} m left, then "
        f"{back.forward_m:+.2f} m / {back.left_m:+.2f} m; the floor moved ({forward.flow_px[0]:+.0f}, "
        f"{forward.flow_px[1]:+.0f}) px then ({back.flow_px[0]:+.0f}, {back.flow_px[1]:+.0f}) px")
    if not landed:
        report.problems.append("the drone did not report landed within 20 s of the land command.")
    report.problems += judge(forward, back, profile, source, distance_m)


def judge(forward: Leg, back: Leg, profile: PlatformProfile, source: str, distance_m: float) -> list[str]:
    """The problems a forward and a back leg show, each naming the profile setting."""
    conv = profile.conventions
    problems = []
    along = (forward.forward_m - back.forward_m) / 2
    across = (forward.left_m - back.left_m) / 2
    moved = max(abs(along), abs(across))
    if moved < MIN_SPEED_MPS:
        problems.append(f"navdata velocity stayed near zero while the drone flew: check "
                        f"conventions.velocity_unit_mps ({conv.velocity_unit_mps:g}) in {source}.")
    elif abs(across) > abs(along):
        problems.append(f"navdata velocity went sideways ({across:+.2f} m left) while the drone flew forward: "
                        f"check conventions.velocity_frame ({conv.velocity_frame}) in {source}.")
    elif along < 0:
        flipped = [-conv.velocity_sign[0], conv.velocity_sign[1]]
        problems.append(f"navdata velocity said backwards while the drone flew forward: set "
                        f"conventions.velocity_sign to {flipped} in {source}.")
    elif not 1 / 3 <= along / distance_m <= 3:
        problems.append(f"navdata velocity adds up to {along:.2f} m for a {distance_m:g} m leg: check "
                        f"conventions.velocity_unit_mps ({conv.velocity_unit_mps:g}) in {source}.")
    tilt = (forward.pitch_rad - back.pitch_rad) / 2
    if tilt < -MIN_TILT_RAD:
        flipped = [conv.attitude_sign[0], -conv.attitude_sign[1], conv.attitude_sign[2]]
        problems.append(f"navdata pitch said nose-up while the drone accelerated forward: set "
                        f"conventions.attitude_sign to {flipped} in {source}.")
    flow_x = (forward.flow_px[0] - back.flow_px[0]) / 2
    flow_y = (forward.flow_px[1] - back.flow_px[1]) / 2
    if math.hypot(flow_x, flow_y) < MIN_FLOW_PX:
        problems.append("the bottom-camera picture did not move while the drone flew: is the floor "
                        "textured and lit?")
    else:
        rotation = rotation_fix(flow_x, flow_y, conv.camera_rotation_deg)
        if rotation is not None:
            problems.append(f"the floor moved toward the picture's {_side(flow_x, flow_y)} while the drone "
                            f"flew forward (it should move toward the bottom): set "
                            f"conventions.camera_rotation_deg to {rotation} in {source}.")
    return problems


def rotation_fix(flow_x: float, flow_y: float, rotation_deg: int) -> int | None:
    """The camera_rotation_deg that makes forward flight move the floor down the picture,
    or None when it already does. A picture turned 90 deg clockwise too far shows the
    floor moving left, so the rotation goes back by 90."""
    if abs(flow_y) >= abs(flow_x):
        return None if flow_y > 0 else (rotation_deg + 180) % 360
    return (rotation_deg - 90) % 360 if flow_x < 0 else (rotation_deg + 90) % 360


def _side(flow_x: float, flow_y: float) -> str:
    if abs(flow_y) >= abs(flow_x):
        return "bottom" if flow_y > 0 else "top"
    return "left" if flow_x < 0 else "right"


# The command line --------------------------------------------------------------------------
class _Counted(logging.Handler):
    """Counts the records it is given (the link messages a check keeps to itself)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        self.count += 1


@contextlib.contextmanager
def link_messages(verbose: bool) -> Iterator[_Counted]:
    """The backends' own messages (a refused datagram, a malformed packet) while the check
    runs: on stderr, indented, with `verbose`; otherwise only counted, so the check says
    its problems in its own sentences. Restores the `robots` logger afterwards."""
    logger = logging.getLogger("robots")
    counted = _Counted()
    shown = logging.StreamHandler(sys.stderr)
    shown.setFormatter(logging.Formatter("  link: %(message)s"))
    saved = logger.propagate, logger.level
    logger.addHandler(counted)
    if verbose:
        logger.addHandler(shown)
        logger.setLevel(logging.INFO)
    logger.propagate = False
    try:
        yield counted
    finally:
        logger.removeHandler(counted)
        logger.removeHandler(shown)
        logger.propagate, _ = saved
        logger.setLevel(saved[1])


def made_folders(folder: Path) -> list[Path]:
    """Make `folder` and its missing parents; returns those it made, deepest first."""
    missing = [f for f in (folder, *folder.parents) if not f.exists()]
    folder.mkdir(parents=True, exist_ok=True)
    return missing


def remove_if_empty(folders: list[Path]) -> None:
    """Remove the folders a command made (deepest first) that it left empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:          # not empty (a frame, a user's file) or gone: kept
            return


def add_drone_command(sub: argparse._SubParsersAction, parser_class: type) -> argparse.ArgumentParser:
    """Add `cosearch drone check` to `sub`; returns the `drone` parser."""
    drone = sub.add_parser("drone", help="real-drone bring-up")
    dsub = drone.add_subparsers(dest="drone_command", metavar="ACTION", parser_class=parser_class)
    check = dsub.add_parser("check", help="connect, report versions, battery, link, navdata and video; "
                                          "--fly also checks the profile's conventions in flight")
    check.add_argument("url", metavar="URL", help="tello://HOST or ardrone2://HOST (ports as query parameters)")
    check.add_argument("--profile", default=None,
                       help="platform profile name or YAML file (default: the URL's, tello or ardrone2)")
    check.add_argument("--seconds", type=float, default=3.0, help="how long to watch navdata and video (default 3)")
    check.add_argument("--out", type=Path, default=Path("runs/drone-check/bottom.png"),
                       help="PNG for one bottom-camera frame (default runs/drone-check/bottom.png)")
    check.add_argument("--fly", action="store_true",
                       help="also take off, fly ~0.3 m forward and back, land, and check the conventions")
    check.add_argument("--distance", type=float, default=0.3, help="metres per leg with --fly (default 0.3)")
    check.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the connection")
    check.add_argument("--verbose", action="store_true",
                       help="also print the backend's own link messages (refused datagrams, malformed packets)")
    return drone


def run_drone_command(args: argparse.Namespace, usage_error: type[Exception]) -> int:
    """Run `cosearch drone check`; bad arguments raise `usage_error` (one sentence). The
    folders made for --out are removed again when the check leaves nothing in them."""
    if args.drone_command != "check":
        raise usage_error("cosearch drone: expected an action, check (see --help)")
    for name, low, high in (("seconds", 0.5, 60.0), ("distance", 0.1, 1.0), ("timeout", 1.0, 120.0)):
        value = getattr(args, name)
        if not math.isfinite(value) or not low <= value <= high:
            raise usage_error(f"cosearch drone check: --{name} must be from {low:g} to {high:g}, got {value:g}")
    if args.out.suffix.lower() != ".png":
        raise usage_error(f"cosearch drone check: --out {args.out}: expected a .png file name")
    try:
        made = made_folders(args.out.parent)       # removed again if the check writes nothing there
    except OSError as exc:
        raise usage_error(f"cosearch drone check: --out {args.out}: cannot create its folder "
                          f"({exc.strerror or exc})") from None
    try:
        return _check(args, usage_error)
    finally:
        remove_if_empty(made)


def _check(args: argparse.Namespace, usage_error: type[Exception]) -> int:
    if args.out.is_dir():
        raise usage_error(f"cosearch drone check: --out {args.out}: is a directory, expected a .png file name")
    try:
        name = args.profile or drone_profile(args.url)
        profile = load_profile(name)
        drone = open_drone(args.url, WallClock(), profile)
    except ValueError as exc:     # open_drone words it for --drone; here the URL is an argument
        raise usage_error(f"cosearch drone check: {str(exc).replace('--drone ', 'URL ', 1)}") from None
    # A bundled profile is not edited in place: the user flies a copy with --profile FILE.
    source = name if name.endswith((".yaml", ".yml")) else \
        f"your copy of robots/platforms/{name}.yaml (pass it as --profile FILE)"
    report = CheckReport()
    print(f"cosearch drone check {args.url} (profile {profile.name})")
    with link_messages(args.verbose) as messages:
        try:
            try:
                drone.connect(args.timeout)
            except (ConnectionError, OSError) as exc:
                report.problems.append(f"could not connect: {str(exc).rstrip('.')}.")
            except ImportError as exc:
                report.problems.append(f"video needs PyAV: {exc}.")
            else:
                check_link(drone, profile, args.seconds, args.out, report)
                if args.fly:
                    check_flight(drone, profile, source, args.distance, report)
        finally:
            drone.close()
    for line in report.lines:
        print(f"  {line}")
    for problem in report.problems:
        print(f"problem: {problem}", file=sys.stderr)
    hidden = f" (--verbose shows the link's {messages.count} own messages)" if messages.count and not args.verbose else ""
    print("all is well" if report.ok else f"{len(report.problems)} problem(s){hidden}")
    return 0 if report.ok else 1
