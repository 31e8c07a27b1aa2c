"""The camera's H.264 stream and what it does to logs (issue 12), measured in one run.

- Codec cost: encode + decode of one 640x360 frame at nominal noise through the ARDrone 2.0
  profile's encoder, as the simulated camera does it (the stream frame handed over as I420,
  decoded to BGR), as a ratio to what logging the same frame (BGR) cost in format 1.x (a
  foxglove.RawImage into a zstd level-1 MCAP, 2 MB chunks, as logs.recorder did), and to
  bare zstd level 1 of its bytes. Target <= 1.5x (of the format 1.x frame path).
- The simulated camera's stream path (issue 18): noise, scaling to the stream and encode of
  one frame, with the stream frame made as I420 at the sensor's resolution (what the
  simulated drone does) and as a 640x360 BGR frame converted by the encoder, interleaved
  frame by frame on the same renders (a paired comparison, so the machine's load hits both).
- Log size of a full-rate `cobot_search` (office, seed 0, nominal noise): the file in MB
  (target <= 30), its average per tick in kB (<= 17) and /bt/status's average JSON per
  tick in bytes (<= 1000).
- Logging cost: the recorder's time per tick, medians of 30-tick means (<= 0.5 ms).
- Replay of that log: ms per tick (decoding the video included).

Times are CPU time of this process (`time.process_time`): the code measured runs on one
thread, and the machine is shared, so wall time would measure the neighbours. Per-frame
costs are means (chunk flushes land on a few frames and belong to the cost)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import foxglove
import numpy as np
import zstandard
from foxglove import Context
from foxglove.channels import RawImageChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import RawImage
from mcap.reader import make_reader

from control.command import VelocityCommand
from logs import messages as m
from bench.bench_logs import record_timed
from mission.replay import check
from mission.missions import sim_mission
from mission.worlds import resolve_world
from robots.profiles import load_profile
from robots.sim.simulator import Scene, Simulation
from robots.video import H264Decoder, H264Encoder
from robots.sim.noise import CameraNoise

TREE, WORLD, SEED = "cobot_search", "office", 0
FRAMES = 90
WINDOW = 30


def _frames(scene: Scene) -> list[np.ndarray]:
    """Clean renders plus nominal noise, as the camera hands them to its encoder (I420)."""
    profile = load_profile("ardrone2")
    sim = Simulation(scene, profile, seed=SEED, noise="nominal")
    cam = profile.camera
    noise = CameraNoise(profile.noise["nominal"], np.random.default_rng(SEED), cam.height, cam.width, cam.sensor_scale)
    sim.drone.takeoff()
    frames = []
    while len(frames) < FRAMES:
        sim.drone.send(VelocityCommand(vx=0.2))
        sim.step()
        frame, _ = noise.apply(sim.renderer.render(sim.drone.camera_pose(), sim.cobot.pose), i420=True)
        if frame is not None:
            frames.append(frame.copy())
    return frames


def _codec_rows(scene: Scene) -> list[dict]:
    frames = _frames(scene)
    profile = load_profile("ardrone2")
    encoder = H264Encoder.for_camera(640, 360, 30.0, profile.codec)
    decoder = H264Decoder()
    compressor = zstandard.ZstdCompressor(level=1)
    codec, zstd, raw_log = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        context = Context()
        options = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_level=1, compression_threads=0,
                                   chunk_size=2 * 1024 * 1024)
        writer = foxglove.open_mcap(Path(tmp) / "raw.mcap", context=context, writer_options=options)
        channel = RawImageChannel(m.IMAGE, context=context)
        for i, planes in enumerate(frames):
            t0 = time.process_time()
            frame = decoder.decode_access_unit(encoder.encode(planes))[0]
            t1 = time.process_time()
            compressor.compress(frame.tobytes())
            t2 = time.process_time()
            channel.log(RawImage(frame_id="camera", width=640, height=360, encoding="bgr8", step=640 * 3,
                                 data=frame.tobytes()), log_time=i)
            t3 = time.process_time()
            codec.append(t1 - t0)
            zstd.append(t2 - t1)
            raw_log.append(t3 - t2)
        writer.close()
    codec_ms, zstd_ms, raw_ms = (float(np.mean(x)) * 1e3 for x in (codec, zstd, raw_log))
    return [
        {"name": "video: H.264 encode + decode, 640x360 nominal noise", "median_ms": codec_ms, "target_ms": None,
         "frames": len(frames)},
        {"name": "video: format 1.x frame path (RawImage, zstd MCAP)", "median_ms": raw_ms, "target_ms": None,
         "frames": len(frames)},
        {"name": "video: bare zstd level 1 of the raw frame", "median_ms": zstd_ms, "target_ms": None,
         "frames": len(frames)},
        {"name": "video: codec / format 1.x frame path", "median_ms": codec_ms / raw_ms, "target_ms": 1.5,
         "frames": len(frames), "unit": "x"},
        {"name": "video: codec / bare zstd", "median_ms": codec_ms / zstd_ms, "target_ms": None,
         "frames": len(frames), "unit": "x"},
    ]


def _stream_path_rows(scene: Scene) -> list[dict]:
    profile = load_profile("ardrone2")
    cam = profile.camera
    sim = Simulation(scene, profile, seed=SEED, noise="nominal")
    sim.drone.takeoff()
    renders = []
    for _ in range(FRAMES):
        sim.drone.send(VelocityCommand(vx=0.2))
        sim.step()
        renders.append(sim.renderer.render(sim.drone.camera_pose(), sim.cobot.pose).copy())
    paths = {}
    for name, i420 in (("bgr", False), ("i420", True)):
        # The same seed for both: the same noise draws, so the same frames are dropped.
        paths[name] = (CameraNoise(profile.noise["nominal"], np.random.default_rng(SEED), cam.height, cam.width,
                                   cam.sensor_scale), H264Encoder.for_camera(cam.width, cam.height, 30.0, profile.codec),
                       i420)
    times: dict[str, list[float]] = {"bgr": [], "i420": []}
    for _ in range(3):
        for render in renders:
            for name, (noise, encoder, i420) in paths.items():
                frame = render.copy()
                t0 = time.process_time()
                stream, _ = noise.apply(frame, i420=i420)
                if stream is not None:
                    encoder.encode(stream)
                times[name].append(time.process_time() - t0)
    bgr, i420 = (float(np.median(times[k])) * 1e3 for k in ("bgr", "i420"))
    frames = len(times["bgr"])
    return [
        {"name": "video: camera noise + stream frame + encode, I420 at sensor resolution", "median_ms": i420,
         "target_ms": None, "frames": frames},
        {"name": "video: the same through a 640x360 BGR frame", "median_ms": bgr, "target_ms": None, "frames": frames},
        {"name": "video: I420 path / BGR path", "median_ms": i420 / bgr, "target_ms": None, "frames": frames,
         "unit": "x"},
    ]


def _log_rows(scene: Scene) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        # Frames made in step: process time would count the camera thread inside the recorder.
        result, per_tick, _ = record_timed(sim_mission(TREE, scene, seed=SEED, noise="nominal", frames_ahead=False),
                                           path, clock=time.process_time)
        size = path.stat().st_size
        status_bytes = 0
        with open(path, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages([m.BT_STATUS]):
                status_bytes += len(message.data)
        t0 = time.process_time()
        report = check(path)
        replay = time.process_time() - t0
        assert report.identical, report.summary()
    ticks = len(per_tick)
    means = [float(np.mean(per_tick[i:i + WINDOW])) for i in range(0, ticks - WINDOW + 1, WINDOW)]
    return [
        {"name": f"logs: full-rate {TREE} log ({result.status})", "median_ms": size / 1e6, "target_ms": 30.0,
         "frames": ticks, "unit": "MB"},
        {"name": "logs: average per tick", "median_ms": size / ticks / 1e3, "target_ms": 17.0, "frames": ticks,
         "unit": "kB"},
        {"name": "logs: /bt/status JSON per tick", "median_ms": status_bytes / ticks, "target_ms": 1000.0,
         "frames": ticks, "unit": "B"},
        {"name": "logs: recorder time per tick (H.264 topic)", "median_ms": float(np.median(means)) * 1e3,
         "target_ms": 0.5, "frames": ticks},
        {"name": f"logs: replay one tick, video decoded ({report.ticks / replay:.0f} ticks/s)",
         "median_ms": replay / report.ticks * 1e3, "target_ms": None, "frames": report.ticks},
    ]


def run() -> list[dict]:
    cv2.setNumThreads(1)
    scene = Scene.build(resolve_world(WORLD))
    return _codec_rows(scene) + _stream_path_rows(scene) + _log_rows(scene)


if __name__ == "__main__":
    for row in run():
        print(row)
