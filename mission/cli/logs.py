"""The log commands of the `cosearch` CLI:

    cosearch replay LOG [LOG ...] [--tree OTHER.xml] [--leaves F.py] [--every-kernel]
                                                              exit 0 identical, 1 diverged, 2 bad file
    cosearch log info LOG [--json]
    cosearch log export LOG --video out.mp4 [--raw]   annotated H.264; --raw: the logged H.264, remuxed
    cosearch log export LOG --btlog out.btlog [--leaves F.py]   Groot2's tree log, replayed from the MCAP
    cosearch log repair LOG --out FIXED.mcap

A bad file or argument is one sentence on stderr and exit 2, never a traceback."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import TextIO


from logs.reader import LogError, McapLog
from robots.errors import CosearchError
from mission.cli.common import EXIT_FAILED, EXIT_OK, EXIT_USAGE, add_leaves_option, cli_registry
from mission.leaves import check_log_leaves
from mission.replay import check, logged_vision
from mission.missions import tree_path
from mission.kernel_matrix import cells, replay_in_cell
from logs.repair import repair
from logs import messages as m
from logs.reader import REPLAY_TOPICS
from logs.mp4 import AnnotatedVideo, VideoError, check_video_path, remux_h264

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add `replay` and `log {info,export}`."""
    replay = subparsers.add_parser("replay", help="re-run a logged mission's tree on its log and compare, bit for bit")
    replay.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="one or more .mcap written by cosearch run")
    replay.add_argument("--every-kernel", action="store_true",
                        help="replay under each kernel cell this CPU can stand in for (OpenCV's IPP and SIMD "
                             "levels, NumPy's and glibc's; mission.kernel_matrix), each in its own process")
    replay.add_argument("--tree", type=Path, help="replay this tree (XML file or bundled tree name) instead of "
                                                  "the one attached to the log")
    add_leaves_option(replay)
    replay.set_defaults(handler=run_log_command)
    log = subparsers.add_parser("log", help="look at a mission log (MCAP)")
    log.set_defaults(handler=run_log_command)
    actions = log.add_subparsers(dest="log_command", metavar="ACTION", parser_class=type(log))
    info = actions.add_parser("info", help="duration, ticks, topics, metadata, result, truncation")
    info.add_argument("log", type=Path)
    info.add_argument("--json", action="store_true", help="print it as JSON")
    info.add_argument("--verify", action="store_true", help="also read every record and check every CRC")
    fix = actions.add_parser("repair", help="rewrite a cut log (a killed run's) into a complete, indexed MCAP")
    fix.add_argument("log", type=Path)
    fix.add_argument("--out", type=Path, required=True, help="the repaired .mcap to write (a new file)")
    export = actions.add_parser("export", help="the camera with the detections drawn, as a video; or the tree's "
                                               "statuses as Groot2's .btlog")
    export.add_argument("log", type=Path)
    export.add_argument("--video", type=Path, default=None,
                        help="the .mp4 to write: the camera with the detections drawn, re-encoded as H.264 "
                             "(libx264, yuv420p), which players and browsers play")
    export.add_argument("--raw", action="store_true",
                        help="with --video: instead, the H.264 the camera sent, remuxed into the MP4 as it is "
                             "(lossless, not re-encoded; no detections drawn)")
    export.add_argument("--btlog", type=Path, default=None,
                        help="the .btlog to write: the tree replayed on the log, its statuses as BT.CPP's "
                             "FileLogger2 writes them (Groot2 opens it)")
    add_leaves_option(export)


def run_log_command(args: argparse.Namespace, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """Run `replay` or `log ...` from parsed arguments; returns the exit code."""
    out = out or sys.stdout
    err = err or sys.stderr
    try:
        if args.command == "replay":
            return _replay(args, out)
        if args.command == "log":
            if args.log_command == "info":
                return _info(args, out)
            if args.log_command == "export":
                return _export(args, out)
            if args.log_command == "repair":
                return _repair(args, out)
            print("cosearch log: expected an action, info, export or repair (see --help)", file=err)
            return EXIT_USAGE
        print(f"cosearch: not a log command: {args.command}", file=err)
        return EXIT_USAGE
    except CosearchError as exc:
        print(f"cosearch: {exc}", file=err)
        return EXIT_USAGE


def _replay(args: argparse.Namespace, out: TextIO) -> int:
    tree = args.tree
    if tree is not None and not tree.is_file():

        tree = tree_path(str(tree))
        if not tree.is_file():
            raise LogError(f"--tree {args.tree}: no such file")
    if args.every_kernel:
        return _replay_every_kernel(args, out)
    registry = cli_registry(args)
    identical = True
    for log in args.logs:
        notes = check_log_leaves(log, registry)
        report = check(log, tree, registry=registry)
        prefix = f"{log}: " if len(args.logs) > 1 else ""
        print(prefix + report.summary(), file=out)
        for note in notes + report.notes:
            print(f"  note: {note}", file=out)
        identical = identical and report.identical
    return EXIT_OK if identical else EXIT_FAILED


def _replay_every_kernel(args: argparse.Namespace, out: TextIO) -> int:
    """Each log under each kernel cell (mission.kernel_matrix): one line a cell."""
    if args.tree is not None or args.leaves:
        raise LogError("--every-kernel replays each log with its own tree and the bundled leaves; "
                       "drop --tree and --leaves")
    for log in args.logs:
        with McapLog(log):     # a bad file is one sentence here, not nine
            pass
    identical = True
    for c in cells():
        result = replay_in_cell(c, list(args.logs))
        verdict = "identical" if result.identical else "DIVERGED"
        print(f"{c.name:<17} {verdict}", file=out)
        if not result.identical:
            for line in (result.output + result.errors).splitlines():
                print(f"    {line}", file=out)
        identical = identical and result.identical
    return EXIT_OK if identical else EXIT_FAILED


def _repair(args: argparse.Namespace, out: TextIO) -> int:
    if args.out.suffix != ".mcap":
        raise LogError(f"--out {args.out}: expected a file name ending in .mcap")
    report = repair(args.log, args.out)
    state = (f"cut short at byte {report.complete_bytes:,} of {report.original_bytes:,}" if report.was_truncated
             else "complete already")
    print(f"{args.out}: {report.messages} messages carried over from {args.log} ({state}); indexed", file=out)
    return EXIT_OK


def _info(args: argparse.Namespace, out: TextIO) -> int:
    with McapLog(args.log) as log:
        info = log.info()
        if args.verify:
            log.verify()                     # LogError (exit 2) if any CRC fails
            info.notes.append("every record read, every CRC checked: ok")
    if args.json:
        print(json.dumps(info.to_dict(), indent=2), file=out)
        return EXIT_OK

    def say(text: str) -> None:     # text from the log: control characters are shown, not sent
        print(_CONTROL.sub(lambda c: repr(c.group())[1:-1], text), file=out)

    state = "truncated: " + "; ".join(n for n in info.notes if n.startswith("cut short")) if info.truncated else (
        "complete, indexed" if info.indexed else "complete (no index)")
    say(f"{info.path}: {info.size_bytes / 1e6:.1f} MB, {state}")
    say(f"  {info.ticks} ticks"
        + (f" of the tree, then {info.landing_ticks} of the runner's safety landing," if info.landing_ticks else "")
        + f" over {info.duration_s:.2f} s of mission time"
        + ("" if info.replayable else " (light mode: not replayable)"))
    say("  topics:")
    for topic, count in info.topics.items():
        say(f"    {topic:<26} {count:>6}  {info.schemas.get(topic, '')}")
    run = info.metadata.get("cosearch.run", {})
    if run:
        say("  run:")
        for key in sorted(run):
            if key != "packages":
                say(f"    {key}: {run[key]}")
    say(f"  attachments: {', '.join(info.attachments) or 'none'}")
    if info.result is not None:
        r = info.result
        say(f"  result: {r.get('status')} ({r.get('reason')})"
            + (f", {r['mission_time_s']:.1f} s, {r.get('ticks')} ticks" if isinstance(r.get("mission_time_s"), float)
               else ""))
    else:
        say("  result: none (the run did not finish writing its log)")
    for note in info.notes:
        if not note.startswith("cut short"):
            say(f"  note: {note}")
    return EXIT_OK


def _export(args: argparse.Namespace, out: TextIO) -> int:
    if (args.video is None) == (args.btlog is None):
        raise LogError("log export: give one of --video OUT.mp4 or --btlog OUT.btlog")
    if args.btlog is not None:
        return _export_btlog(args, out)
    return _export_video(args, out)


def _export_btlog(args: argparse.Namespace, out: TextIO) -> int:
    target = args.btlog
    if target.suffix != ".btlog":
        raise LogError(f"--btlog {target}: expected a file name ending in .btlog (Groot2 opens no other)")
    if target.exists():
        raise LogError(f"--btlog {target}: already exists; give another path or remove it")
    if not target.parent.is_dir():
        raise LogError(f"--btlog {target}: the folder {target.parent} does not exist")
    try:
        report = check(args.log, registry=cli_registry(args), btlog=target)
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    if not report.identical:
        target.unlink(missing_ok=True)
        raise LogError(f"{args.log}: its tree does not replay identically ({report.first_divergence.describe()}), "
                       "so its statuses cannot be rebuilt for a .btlog")
    print(f"wrote {target} ({report.ticks} ticks of the tree, replayed from {args.log})", file=out)
    return EXIT_OK


def _export_video(args: argparse.Namespace, out: TextIO) -> int:
    try:
        if args.raw:
            with McapLog(args.log) as log:
                log.check_data_crc()
                check_video_path(args.video)
                units = remux_h264(log.access_units(), args.video)
            if units == 0:
                raise LogError(f"{args.log}: the log holds no H.264 video to remux (from a keyframe on)")
            cut = "; the log was cut short, so the video ends with its last complete record" if log.truncated else ""
            print(f"wrote {args.video} ({units} access units remuxed, not re-encoded{cut})", file=out)
            return 0
        with McapLog(args.log) as log:
            log.check_data_crc()      # a damaged log is refused before a frame is written
            vision = logged_vision(log)    # for the frames no leaf looked at, which the log does not detect
            with AnnotatedVideo(args.video, _frame_rate(log)) as video:
                for tick in log.ticks(REPLAY_TOPICS + [m.DETECTIONS]):
                    found = tick.detections
                    if not tick.looked and vision is not None and tick.frame is not None:
                        found = vision.detect(tick.frame, tick.stamp_ns)
                    video.add(tick.frame, found)
    except VideoError as exc:
        raise LogError(str(exc)) from None
    if video.frames == 0:
        raise LogError(f"{args.log}: the log holds no camera frames to export")
    cut = "; the log was cut short, so the video ends with its last complete tick" if log.truncated else ""
    print(f"wrote {video.path} ({video.frames} frames at {video.fps:g} fps{cut})", file=out)
    return EXIT_OK


def _frame_rate(log: McapLog) -> float:
    """The camera rate from the attached platform profile (30 fps if there is none)."""
    import yaml

    try:
        profile = yaml.safe_load(log.attachments().get("profile.yaml", b"").decode("utf-8")) or {}
        rate = float(profile["camera"]["frame_rate"])
    except (KeyError, TypeError, ValueError, yaml.YAMLError):
        return 30.0
    return rate if 1.0 <= rate <= 240.0 else 30.0
