"""The `cosearch` command line.

Every user mistake (a bad argument, a broken file) ends as one sentence on stderr and exit
code 2, never a traceback."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2

from mission.args import non_negative_int
from robots.profiles import NOISE_LEVELS, load_profile, profile_names
from robots.schema import ConfigError

EXIT_USAGE = 2


class UsageError(Exception):
    """A bad command-line argument; the message is one sentence."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        raise UsageError(f"{self.prog}: {message} (see --help)")


def _pose(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (3, 4) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,ALT[,YAW_DEG] in metres and degrees, got {text!r}")
    if values[2] <= 0:
        raise argparse.ArgumentTypeError(f"altitude must be positive, got {values[2]:g}")
    return (values[0], values[1], values[2], values[3] if len(values) == 4 else 0.0)


def fault_arg(text: str):
    """`--fault NAME[:param=value,...]` (robots.sim.faults) for argparse."""
    from robots.sim.faults import FaultError, parse_fault
    try:
        return parse_fault(text)
    except FaultError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cosearch", description="Drone + CoBot indoor object search missions.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    demo = sub.add_parser("demo", help="take off from the CoBot, fly 2 m forward, land; write PNGs")
    demo.add_argument("--world", default="paper", help="bundled world name or world YAML (default paper)")
    demo.add_argument("--profile", default="ardrone2", help=f"platform: {', '.join(profile_names())} or a YAML file")
    demo.add_argument("--seed", type=non_negative_int, default=0)
    demo.add_argument("--noise", choices=NOISE_LEVELS, default="nominal")
    demo.add_argument("--distance", type=float, default=2.0, help="metres to fly forward")
    demo.add_argument("--out", type=Path, default=Path("runs/demo"), help="folder for the PNGs")

    run = sub.add_parser("run", help="fly a mission in the simulator (or on a real drone) and print the result")
    run.add_argument("tree", nargs="?", default="cobot_search",
                     help="bundled tree name or BehaviorTree.CPP v4 XML file (default cobot_search)")
    run.add_argument("--world", default=None, help="bundled world name or world YAML (default office)")
    run.add_argument("--drone", default=None, metavar="URL",
                     help="fly a real drone instead of the simulator: tello://HOST or ardrone2://HOST "
                          "(ports as ?command_port=.. / ?at_port=..); nothing is sent without this")
    run.add_argument("--seed", type=non_negative_int, default=0)
    run.add_argument("--noise", choices=NOISE_LEVELS, default="nominal")
    run.add_argument("--controller", choices=("paper", "improved"), default=None,
                     help="controller preset (default: the config's, paper)")
    run.add_argument("--config", type=Path, default=None, help="mission config YAML (default: bundled)")
    run.add_argument("--profile", default=None, help="platform profile (default: the config's)")
    run.add_argument("--out", type=Path, default=None, help="run folder (default runs/<timestamp>)")
    run.add_argument("--json", action="store_true", help="print the result as one JSON object")
    run.add_argument("--log", type=Path, default=None,
                     help="MCAP log to write (default RUN_FOLDER/mission.mcap); lossless, replayable")
    run.add_argument("--no-log", action="store_true", help="do not record an MCAP log")
    run.add_argument("--video", type=Path, default=None, metavar="MP4",
                     help="also write the camera with the detections drawn as an MP4")
    run.add_argument("--live", action="store_true",
                     help="also stream to the Foxglove app over WebSocket on 127.0.0.1:8765")
    run.add_argument("--fault", type=fault_arg, action="append", default=[], metavar="NAME[:PARAM=VALUE,...]",
                     help="inject a seeded fault in the simulator, repeatable: frame_drop, frozen_camera, "
                          "latency_spike, command_loss, gust, occluded_target, moved_target, cobot_blocked, "
                          "battery_drain (e.g. gust:speed=0.5,at=8)")

    detect = sub.add_parser("detect", help="detect named markers in an image (for tuning thresholds)")
    detect.add_argument("image", type=Path, help="a BGR image file (PNG, JPEG, ...)")
    detect.add_argument("--marker", action="append", required=True, metavar="NAME=SPEC",
                        help="SPEC: a colour (pink, red, orange, yellow, green, blue), apriltag:ID or "
                             "aruco:ID[:DICTIONARY]; repeatable")
    detect.add_argument("--all", action="store_true", help="every blob, not only the largest per marker")
    detect.add_argument("--json", action="store_true", help="print the detections as JSON")
    detect.add_argument("--out", type=Path, help="write the image with the detections drawn (PNG)")

    from mission.tree_cli import add_tree_commands
    add_tree_commands(sub, _Parser)
    from mission.log_cli import add_log_commands
    add_log_commands(sub, _Parser)
    from mission.sweep_cli import add_sweep_command
    add_sweep_command(sub, _Parser)

    world = sub.add_parser("world", help="look at a world file")
    wsub = world.add_subparsers(dest="world_command", metavar="ACTION", parser_class=_Parser)
    show = wsub.add_parser("show", help="top-down plan: places, corridors, markers, CoBot start")
    show.add_argument("world", help="bundled world name or world YAML")
    show.add_argument("--out", type=Path, required=True, help="PNG to write")
    camera = wsub.add_parser("camera", help="what the bottom camera sees from a pose")
    camera.add_argument("world", help="bundled world name or world YAML")
    camera.add_argument("--pose", type=_pose, required=True, metavar="X,Y,ALT[,YAW_DEG]")
    camera.add_argument("--seed", type=non_negative_int, default=0)
    camera.add_argument("--noise", choices=NOISE_LEVELS, default="nominal")
    camera.add_argument("--profile", default="ardrone2")
    camera.add_argument("--out", type=Path, required=True, help="PNG to write")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        if args.command == "demo":
            return _demo(args)
        if args.command == "run":
            return _run(args)
        if args.command == "detect":
            return _detect(args)
        if args.command == "sweep":
            from mission.sweep_cli import run_sweep_command
            return run_sweep_command(args)
        if args.command in ("replay", "log"):
            from mission.log_cli import run_log_command
            return run_log_command(args)
        if args.command == "tree":
            from mission.missions import mission_registry
            from mission.tree_cli import run_tree_command
            return run_tree_command(args, mission_registry())
        if args.command == "world":
            if args.world_command == "show":
                return _world_show(args)
            if args.world_command == "camera":
                return _world_camera(args)
            raise UsageError("cosearch world: expected an action, show or camera (see --help)")
    except (UsageError, ConfigError) as exc:
        print(f"cosearch: {exc}" if isinstance(exc, ConfigError) else str(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("cosearch: interrupted", file=sys.stderr)
        return 130
    return 0


def _check_png(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise UsageError(f"cosearch: --out {path}: expected a .png file name")
    if path.exists() and path.is_dir():
        raise UsageError(f"cosearch: --out {path}: is a directory, expected a .png file name")


def _run(args: argparse.Namespace) -> int:
    import json

    from mission.config import load_config
    from mission.missions import sim_mission, tree_path
    from mission.plots import FlightTrace, save_trajectory
    from mission.worlds import resolve_world
    from mission.xml import TreeError

    config = load_config(args.config)
    if args.drone is not None:
        if args.fault:
            raise UsageError("cosearch run: --fault: faults are injected in the simulator; drop --fault with --drone")
        return _run_hardware(args, config)
    world = resolve_world(args.world or "office")
    try:
        tree = str(tree_path(args.tree))
        mission = sim_mission(tree, world, seed=args.seed, noise=args.noise, controller=args.controller,
                              config=config, profile=args.profile, faults=args.fault)
    except TreeError as exc:
        raise UsageError(f"cosearch: {exc}") from None
    out, log = _run_folder(args)
    from logs.video import MissionVideo, VideoError

    trace = FlightTrace()
    mission.runner.observers.append(trace)
    try:
        video = MissionVideo(args.video, mission.profile.camera.frame_rate) if args.video else None
    except VideoError as exc:
        raise UsageError(f"cosearch run: {exc}") from None
    if video is not None:
        mission.runner.observers.append(video)
    try:
        result = _fly(mission, args, log, tree=tree, world=world.name, seed=str(args.seed), noise=args.noise)
    finally:
        if video is not None:
            video.close()
    summary = {"tree": tree, "world": world.name, "seed": args.seed, "noise": args.noise,
               "controller": mission.config.controller, "close_legs_on": mission.config.close_legs_on,
               "landed_on_cobot": result.landed_on_cobot, **result.to_dict()}
    if mission.sim.faults:
        summary["faults"] = mission.sim.faults.to_dict()     # as drawn, and when each began
    (out / "result.json").write_text(json.dumps(summary, indent=2) + "\n")
    landing = mission.sim.landing
    save_trajectory(world, mission.sim.scene.floor, trace, out / "trajectory.png",
                    sighting=result.target_seen_m, landing=(landing.x, landing.y) if landing else None,
                    title=f"{Path(tree).stem} in '{world.name}', seed {args.seed}: {result.status}")
    if args.json:
        print(json.dumps(summary))
        return result.exit_code
    err = f"{result.landing_error_m * 100:.1f} cm from the pad centre" if result.landing_error_m is not None else "-"
    seen = (f"at {result.target_seen_s:.1f} s, pixel ({result.target_seen_px[0]:.0f}, {result.target_seen_px[1]:.0f})"
            if result.found else "never")
    print(f"cosearch run: {Path(tree).stem} in {world.name}, seed {args.seed}, noise {args.noise}, "
          f"controller {mission.config.controller}, legs closed on {mission.config.close_legs_on}")
    print(f"  result        {result.status}: {result.reason}")
    if mission.sim.faults:
        print(f"  faults        {mission.sim.faults.describe()}")
    print(f"  target seen   {seen}")
    print(f"  landed        {'on the CoBot' if result.landed_on_cobot else 'on the floor' if result.landed else 'no'}, {err}")
    print(f"  mission time  {result.mission_time_s:.1f} s in {result.ticks} ticks "
          f"({result.wall_time_s:.1f} s wall, {result.real_time_factor:.0f}x real time)")
    files = ["result.json", "trajectory.png"] + ([log.name] if log else [])
    print(f"  run folder    {out}/ ({', '.join(files)})" + (f"; video {video.path}" if video else ""))
    return result.exit_code


def _run_folder(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """The run folder (made) and the log path (None with --no-log), after checking both."""
    import time as _time

    out = args.out or Path("runs") / _time.strftime("%Y%m%d-%H%M%S")
    log = None if args.no_log else (args.log or out / "mission.mcap")
    if log is not None and log.exists():
        raise UsageError(f"cosearch run: --log {log}: already exists; give another path or remove it")
    out.mkdir(parents=True, exist_ok=True)
    return out, log


def _fly(mission, args: argparse.Namespace, log: Path | None, **metadata: str):
    """Run a mission with the progress display, recorded unless there is no log to write."""
    from mission.recording import record_mission
    from mission.progress import MissionProgress

    with MissionProgress(sys.stderr if args.json else sys.stdout) as progress:
        mission.runner.observers.append(progress)
        if log is None and not args.live:
            return mission.run()
        return record_mission(mission, log, live=args.live, **metadata)


def _run_hardware(args: argparse.Namespace, config) -> int:
    """`cosearch run --drone URL`: the same tree, config and log, on a real drone."""
    import json

    from mission.missions import hardware_mission, tree_path
    from mission.xml import TreeError

    for option, given in (("--world", args.world), ("--video", args.video)):
        if given is not None:
            raise UsageError(f"cosearch run: {option} is for simulated runs; drop it with --drone")
    try:
        tree = str(tree_path(args.tree))
        mission = hardware_mission(tree, args.drone, controller=args.controller, config=config,
                                   profile=args.profile)
    except TreeError as exc:
        raise UsageError(f"cosearch: {exc}") from None
    except ValueError as exc:
        raise UsageError(f"cosearch run: {exc}") from None
    out, log = _run_folder(args)
    print(f"cosearch run: {Path(tree).stem} on {args.drone} ({mission.profile.name}); Ctrl-C lands the drone",
          file=sys.stderr if args.json else sys.stdout)
    try:
        result = _fly(mission, args, log, tree=tree)
    except ConnectionError as exc:
        print(f"cosearch run: --drone {args.drone}: {exc}", file=sys.stderr)
        return 1
    summary = {"tree": tree, "drone": args.drone, "profile": mission.profile.name,
               "controller": mission.config.controller, "close_legs_on": mission.config.close_legs_on,
               **result.to_dict()}
    (out / "result.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary))
        return result.exit_code
    print(f"  result        {result.status}: {result.reason}")
    print(f"  target seen   {'at %.1f s' % result.target_seen_s if result.found else 'never'}")
    print(f"  landed        {'yes' if result.landed else 'NO: check the drone'}")
    print(f"  mission time  {result.mission_time_s:.1f} s in {result.ticks} ticks")
    print(f"  run folder    {out}/ (result.json{', ' + log.name if log else ''})")
    return result.exit_code


def marker_spec(text: str) -> tuple[str, dict]:
    """`target=pink`, `pad=apriltag:3`, `tag=aruco:7:DICT_4X4_50` -> (name, Vision spec)."""
    name, sep, spec = text.partition("=")
    if not sep or not name or not spec:
        raise UsageError(f"cosearch detect: --marker {text!r}: expected NAME=SPEC, like target=pink")
    kind, _, rest = spec.partition(":")
    if kind in ("apriltag", "aruco"):
        tag, _, dictionary = rest.partition(":")
        if not tag.isdigit():
            raise UsageError(f"cosearch detect: --marker {text!r}: expected {kind}:ID with an integer id")
        value: dict = {kind: int(tag)}
        if dictionary:
            value["dictionary"] = dictionary
        return name, value
    return name, {"colour": spec}


def _detect(args: argparse.Namespace) -> int:
    import json

    from perception import Vision
    from perception.annotate import draw_detections

    specs = dict(marker_spec(m) for m in args.marker)
    try:
        vision = Vision(specs)
    except ValueError as exc:
        raise UsageError(f"cosearch detect: --marker: {exc}") from None
    if args.out is not None:
        _check_png(args.out)
    if not args.image.is_file():
        raise UsageError(f"cosearch detect: {args.image}: no such image file")
    frame = cv2.imread(str(args.image), cv2.IMREAD_COLOR)
    if frame is None:
        raise UsageError(f"cosearch detect: {args.image}: not an image OpenCV can read")
    found = vision.detect(frame, 0)
    chosen = {name: list(dets) if args.all else list(dets[:1]) for name, dets in found.items()}
    if args.json:
        print(json.dumps({"image": str(args.image), "width": frame.shape[1], "height": frame.shape[0],
                          "detections": {n: [d.to_dict() for d in ds] for n, ds in chosen.items()}}))
    else:
        print(f"{args.image}: {frame.shape[1]}x{frame.shape[0]}")
        for name, dets in chosen.items():
            if not dets:
                print(f"  {name:<10} not found")
            for d in dets:
                extra = f"  id {d.tag_id}  yaw {math.degrees(d.yaw):.1f} deg" if d.tag_id is not None else ""
                print(f"  {name:<10} ({d.u:7.2f}, {d.v:7.2f})  area {d.area:8.0f} px  "
                      f"confidence {d.confidence:.2f}{extra}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(args.out), draw_detections(frame, [d for ds in chosen.values() for d in ds]))
    return 0


def _world_show(args: argparse.Namespace) -> int:
    from mission.plots import save_plan
    from mission.worlds import resolve_world
    from robots.sim.floorplan import build_floor

    _check_png(args.out)
    world = resolve_world(args.world)
    path = save_plan(world, build_floor(world), args.out)
    print(f"wrote {path}: {world.name}, {len(world.places)} places, {len(world.corridors)} corridors, "
          f"{len(world.markers)} markers")
    return 0


def _world_camera(args: argparse.Namespace) -> int:
    from mission.worlds import resolve_world
    from robots.sim.camera import CameraPose
    from robots.sim.noise import CameraNoise
    from robots.sim.simulator import Scene, Simulation
    import numpy as np

    _check_png(args.out)
    world = resolve_world(args.world)
    profile = load_profile(args.profile)
    x, y, alt, yaw_deg = args.pose
    if not world.floor.contains(x, y):
        raise UsageError(f"cosearch: --pose: ({x:g}, {y:g}) is off the floor of {world.name!r} "
                         f"(0..{world.floor.size[0]:g}, 0..{world.floor.size[1]:g})")
    sim = Simulation(Scene.build(world), profile, seed=args.seed, noise=args.noise)
    frame = sim.renderer.render(CameraPose(x, y, alt, math.radians(yaw_deg)), sim.cobot.pose)
    level = profile.noise_level(args.noise)
    # A still frame: sensor noise and exposure, but never "dropped" or "frozen".
    still = type(level)(**{**level.__dict__, "drop_rate": 0.0, "freeze_rate": 0.0})
    cam = profile.camera
    frame, _ = CameraNoise(still, np.random.default_rng(args.seed), cam.height, cam.width, cam.sensor_scale).apply(frame)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), frame)
    print(f"wrote {args.out}: {world.name} from x={x:g} y={y:g} alt={alt:g} m yaw={yaw_deg:g} deg, "
          f"noise {args.noise}, seed {args.seed}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from mission.demo import run_demo
    from mission.worlds import resolve_world
    from robots.sim.simulator import Scene

    if not (math.isfinite(args.distance) and 0.1 <= args.distance <= 20):
        raise UsageError(f"cosearch demo: --distance: expected metres in [0.1, 20], got {args.distance:g}")
    world = resolve_world(args.world)
    profile = load_profile(args.profile)
    result = run_demo(Scene.build(world), profile, args.out, seed=args.seed, noise=args.noise,
                      distance_m=args.distance)
    print(f"cosearch demo: world {world.name}, profile {profile.name}, seed {args.seed}, noise {args.noise}")
    print(f"  took off from the CoBot, drifted {result.takeoff_offset_m:.2f} m during take-off")
    print(f"  flew {result.forward_m:.2f} m forward (planned {result.planned_m:.2f} m, open loop at the "
          f"paper's command vx = 0.05) and drifted {abs(result.sideways_m):.2f} m "
          f"{'left' if result.sideways_m >= 0 else 'right'}")
    print(f"  landed on the {result.landed_on} after {result.seconds:.1f} s simulated ({result.ticks} ticks)")
    print(f"  bottom camera at the end of the flight: {result.camera_png}")
    print(f"  top-down plan with the flown path:      {result.plan_png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
