"""The AR.Drone parsers on bytes captured from a real AR.Drone 2.0 (tests/data/ardrone2/,
node-ar-drone's fixtures, MIT licence in LICENSE.node-ar-drone): every value node-ar-drone's
test/unit/navdata and test/unit/video expect of them, and the frames that decode."""

from __future__ import annotations

import importlib.util
import struct
from pathlib import Path

import pytest

from robots.ardrone.navdata import (OPTION_LAYOUTS, DroneStateBits, NavdataError, navdata_checksum,
                                    parse_navdata)
from robots.ardrone.pave import PaVEReader

DATA = Path(__file__).parent / "data" / "ardrone2"
requires_av = pytest.mark.skipif(importlib.util.find_spec("av") is None,
                                 reason="PyAV is not installed: pip install 'cosearch[ardrone]'")


@pytest.fixture(scope="module")
def navdata() -> bytes:
    return (DATA / "navdata.bin").read_bytes()


def test_the_licence_travels_with_the_fixtures():
    assert "Permission is hereby granted" in (DATA / "LICENSE.node-ar-drone").read_text()


# node-ar-drone's droneState expectations, bit by bit (1 = set).
SET_BITS = {"ALTITUDE_CONTROL", "COMMAND_ACK", "CAMERA_READY", "PIC_VERSION_OK", "ATCODEC_THREAD_ON",
            "NAVDATA_THREAD_ON", "VIDEO_THREAD_ON", "ACQUISITION_THREAD_ON", "COM_WATCHDOG"}


def test_header_state_bits_sequence_and_vision_flag(navdata):
    packet = parse_navdata(navdata)
    assert packet.header == 0x55667788
    for bit in DroneStateBits:
        assert packet.has(bit) == (bit.name in SET_BITS), bit.name
    assert packet.sequence == 300711
    assert packet.vision_flag == 1


def test_demo_option(navdata):
    demo = parse_navdata(navdata).demo
    assert demo.minor_state == 0 and demo.control_state.name == "LANDED"   # FLYING_OK, CTRL_LANDED
    assert demo.battery_pct == 50
    assert (demo.theta_mdeg / 1000, demo.phi_mdeg / 1000, demo.psi_mdeg / 1000) == (2.974, 0.55, 1.933)
    assert demo.altitude_mm == 0
    assert (demo.vx_mmps, demo.vy_mmps, demo.vz_mmps) == pytest.approx(
        (0.0585307739675045, -0.8817979097366333, 0.0), rel=1e-7)
    nav = demo.to_navdata()
    assert nav.battery_pct == 50.0 and nav.altitude_m == 0.0


# node-ar-drone's expectations for the fixed-layout options we decode.
EXPECTED_OPTIONS = {
    "time": {"time": 362979.125},
    "gyros_offsets": {"x": -0.5329172611236572, "y": 0.1788240224123001, "z": 0.0},
    "euler_angles": {"theta": 4866, "phi": 2024},
    "trims": {"angular_rates_r": 0.0, "euler_theta": 3028.916015625, "euler_phi": 1544.318359375},
    "rc_references": {"pitch": 0, "roll": 0, "yaw": 0, "gaz": 0, "ag": 0},
    "vision_raw": {"tx": 1.3266397714614868, "ty": -0.7230937480926514, "tz": 0.0},
    "watchdog": {"watchdog": 4822},
    "video_stream": {"quant": 0, "frame_size": 4597, "frame_number": 46105, "atcmd_sequence": 0,
                     "atcmd_mean_gap": 0, "atcmd_var_gap": 0.0, "atcmd_quality": 0, "bitrate_out": 0,
                     "bitrate_desired": 0, "data0": 0, "data1": 0, "data2": 0, "data3": 0, "data4": 0,
                     "tcp_queue_level": 0, "fifo_queue_level": 0},
    "games": {"double_tap_counter": 0, "finish_line_counter": 0},
    "pressure_raw": {"up": 39148, "ut": 32556, "temperature": 435, "pressure": 101586},
    "wifi": {"link_quality": 1.0},
}


@pytest.mark.parametrize("name", sorted(EXPECTED_OPTIONS))
def test_fixed_layout_options(navdata, name):
    assert parse_navdata(navdata).option(name) == pytest.approx(EXPECTED_OPTIONS[name], rel=1e-7)


def test_every_option_of_the_packet_is_kept():
    packet = parse_navdata((DATA / "navdata.bin").read_bytes())
    assert sorted(packet.options) == list(range(1, 28))      # demo (0) is parsed on its own
    assert set(EXPECTED_OPTIONS) == {name for name, _, _ in OPTION_LAYOUTS.values()}


def test_the_second_header_value_is_accepted(navdata):
    """node-ar-drone accepts 0x55667789 as well as 0x55667788."""
    body = struct.pack("<I", 0x55667789) + navdata[4:-8]
    packet = parse_navdata(body + navdata[-8:-4] + struct.pack("<I", navdata_checksum(body)))
    assert packet.header == 0x55667789 and packet.sequence == 300711


def test_a_corrupted_byte_fails_the_checksum_and_a_cut_packet_is_refused(navdata):
    corrupt = bytearray(navdata)
    corrupt[23] += 1
    with pytest.raises(NavdataError, match="checksum"):
        parse_navdata(bytes(corrupt))
    with pytest.raises(NavdataError):
        parse_navdata(navdata[:-8])
    with pytest.raises(NavdataError, match="header"):
        parse_navdata(bytes([1, 2, 3, 4]) + navdata[4:])


# PaVE -------------------------------------------------------------------------------------
# node-ar-drone's expectations of each capture's first frame (its reserved fields aside).
FIRST_FRAME = {
    "pave.bin": dict(version=2, codec=4, header_size=64, payload_size=2632, encoded_width=640,
                     encoded_height=368, display_width=640, display_height=360, frame_number=17368,
                     timestamp_ms=1792570814, total_chunks=1, chunk_index=0, frame_type=3, control=0,
                     stream_byte_position_lw=72366960, stream_byte_position_uw=0, stream_id=5,
                     total_slices=1, slice_index=0, header1_size=0, header2_size=0, advertised_size=2632),
    "pave-68.bin": dict(version=2, codec=4, header_size=68, payload_size=10180, encoded_width=640,
                        encoded_height=368, display_width=640, display_height=360, frame_number=245401,
                        timestamp_ms=8015353, total_chunks=1, chunk_index=0, frame_type=1, control=0,
                        stream_byte_position_lw=1009151980, stream_byte_position_uw=0, stream_id=1,
                        total_slices=1, slice_index=0, header1_size=14, header2_size=10, advertised_size=10180),
}


@pytest.mark.parametrize("name, count", [("pave.bin", 20), ("pave-68.bin", 5)])
def test_pave_first_frame_every_field(name, count):
    frames = PaVEReader().feed((DATA / name).read_bytes())
    assert len(frames) == count
    header = frames[0].header
    assert {key: getattr(header, key) for key in FIRST_FRAME[name]} == FIRST_FRAME[name]
    assert len(frames[0].payload) == FIRST_FRAME[name]["payload_size"]


@pytest.mark.parametrize("name, count, first_decodable", [("pave.bin", 20, 3), ("pave-68.bin", 5, 0)])
def test_every_pave_frame_reassembles_from_any_split(name, count, first_decodable):
    data = (DATA / name).read_bytes()
    whole = PaVEReader().feed(data)
    reader, split = PaVEReader(), []
    for start in range(0, len(data), 1000):                    # TCP reads of 1000 bytes
        split += reader.feed(data[start:start + 1000])
    assert [f.header for f in split] == [f.header for f in whole] and len(whole) == count
    assert [f.header.frame_number for f in whole] == sorted(f.header.frame_number for f in whole)
    assert reader.skipped_bytes == 0 and reader.buffered == 0
    # The capture starts mid-GOP: the first frame that can decode is the first IDR.
    assert [f.header.frame_type for f in whole].index(1) == first_decodable


@requires_av
@pytest.mark.parametrize("name, decoded", [("pave.bin", 17), ("pave-68.bin", 5)])
def test_frames_from_the_first_idr_on_decode_to_640x360(name, decoded):
    from robots.video import H264Decoder
    frames = PaVEReader().feed((DATA / name).read_bytes())
    start = [f.header.frame_type for f in frames].index(1)
    decoder = H264Decoder()
    images = [image for f in frames[start:] for image in decoder.decode_access_unit(f.payload)]
    assert len(images) == decoded and decoder.errors == 0
    assert all(image.shape == (360, 640, 3) for image in images)
    assert all(image.std() > 5 for image in images)            # a picture, not a grey field
