"""The AR.Drone parsers on bytes captured from a real AR.Drone 2.0 (tests/data/ardrone2/,
node-ar-drone's fixtures, MIT licence in LICENSE.node-ar-drone): every value node-ar-drone's
test/unit/navdata and test/unit/video expect of them, and the frames that decode."""

from __future__ import annotations

import importlib.util
import struct
from pathlib import Path

import pytest

from robots.ardrone.navdata import DroneStateBits, NavdataError, navdata_checksum, parse_navdata
from robots.ardrone.options import OPTION_TAGS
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


# node-ar-drone's expectations (test/unit/navdata/test-parseNavdata.js) of every option,
# under our field names.
Z3, Z4, Z9 = (0.0,) * 3, (0,) * 4, (0.0,) * 9
EXPECTED_OPTIONS = {
    "time": {"time": 362979.125},
    "raw_measures": {"accelerometers": (2040, 2036, 2528), "gyroscopes": (-23, 15, 0),
                     "gyroscopes_110": (0, 0), "battery_mv": 11686, "us_echo_start": 0, "us_echo_end": 0,
                     "us_echo_association": 3758, "us_echo_distance": 0, "us_curve_time": 21423,
                     "us_curve_value": 0, "us_curve_ref": 120, "echo_flag_ini": 1, "echo_num": 1,
                     "echo_sum": 3539193, "alt_temp_mm": 243},
    "phys_measures": {"accelerometer_temp_k": 45.309303283691406, "gyroscope_temp": 55738,
                      "accelerometers": (80.2970962524414, -33.318603515625, -942.5283203125),
                      "gyroscopes": (-0.11236488074064255, 0.06872134655714035, 0.06200997903943062),
                      "alim_3v3": 0, "vref_epson": 0, "vref_idg": 0},
    "gyros_offsets": {"x": -0.5329172611236572, "y": 0.1788240224123001, "z": 0.0},
    "euler_angles": {"theta": 4866, "phi": 2024},
    "references": {"theta": 0, "phi": 0, "theta_i": 0, "phi_i": 0, "pitch": 0, "roll": 0, "yaw": 0,
                   "psi": 0, "vx": 0, "vy": 0, "theta_mod": 0, "phi_mod": 0, "k_vx": 0, "k_vy": 0,
                   "k_mode": 0, "ui_time": 0, "ui_theta": 0, "ui_phi": 0, "ui_psi": 0,
                   "ui_psi_accuracy": 0, "ui_seq": 0},
    "trims": {"angular_rates_r": 0.0, "euler_theta": 3028.916015625, "euler_phi": 1544.318359375},
    "rc_references": {"pitch": 0, "roll": 0, "yaw": 0, "gaz": 0, "ag": 0},
    "pwm": {"motors": Z4, "sat_motors": (255,) * 4, "gaz_feed_forward": 0, "gaz_altitude": 0,
            "altitude_integral": 0, "vz_ref": 0, "u_pitch": 0, "u_roll": 0, "u_yaw": 0, "yaw_u_i": 0,
            "u_pitch_planif": 0, "u_roll_planif": 0, "u_yaw_planif": 0, "u_gaz_planif": 0,
            "motor_currents": Z4, "altitude_prop": 0, "altitude_der": 0},
    "altitude": {"vision": 243, "velocity": 0, "ref": 0, "raw": 243, "observer_acceleration": 0,
                 "observer_altitude": 0, "observer_x": Z3, "observer_state": 0, "estimated_vb": (0.0, 0.0),
                 "estimated_state": 0},
    "vision_raw": {"tx": 1.3266397714614868, "ty": -0.7230937480926514, "tz": 0.0},
    "vision_of": {"dx": (0.0,) * 5, "dy": (0.0,) * 5},
    "vision": {"state": 2, "misc": 0, "phi_trim": 0, "phi_ref_prop": 0, "theta_trim": 0,
               "theta_ref_prop": 0, "new_raw_picture": 0, "capture_theta": 0.05190306529402733,
               "capture_phi": 0.009620788507163525, "capture_psi": 0.033727407455444336,
               "capture_altitude": 243, "capture_time": 362.969,
               "body_v": (0.05845191329717636, -0.8817280530929565, 0.011505687609314919),
               "delta_phi": 0, "delta_theta": 0, "delta_psi": 0, "gold_defined": 0, "gold_reset": 0,
               "gold_x": 0, "gold_y": 0},
    "vision_perf": {"szo": 0, "corners": 0, "compute": 0, "tracking": 0, "trans": 0, "update": 0,
                    "custom": (0.0,) * 20},
    "trackers_send": {"locked": (0,) * 30, "points": (0,) * 60},
    "vision_detect": {"nb_detected": 0, "type": Z4, "xc": Z4, "yc": Z4, "width": Z4, "height": Z4,
                      "dist": Z4, "orientation_angle": (0.0,) * 4, "rotation": Z9 * 4, "translation": Z3 * 4,
                      "camera_source": Z4},
    "watchdog": {"watchdog": 4822},
    "adc_data_frame": {"version": 0, "data_frame": (0,) * 32},
    "video_stream": {"quant": 0, "frame_size": 4597, "frame_number": 46105, "atcmd_sequence": 0,
                     "atcmd_mean_gap": 0, "atcmd_var_gap": 0.0, "atcmd_quality": 0, "bitrate_out": 0,
                     "bitrate_desired": 0, "data": (0,) * 5, "tcp_queue_level": 0, "fifo_queue_level": 0},
    "games": {"double_tap_counter": 0, "finish_line_counter": 0},
    "pressure_raw": {"up": 39148, "ut": 32556, "temperature": 435, "pressure": 101586},
    "magneto": {"mx": 30, "my": -56, "mz": 80, "raw": (189, -100.8984375, -278.4375),
                "rectified": (145.08058166503906, -84.93736267089844, -287.18157958984375),
                "offset": (29.21237564086914, -13.282999038696289, 0), "heading_unwrapped": 0,
                "heading_gyro_unwrapped": 0.00041322660399600863,
                "heading_fusion_unwrapped": 1.933355689048767, "ok": 1, "state": 2,
                "radius": 387.31146240234375, "error_mean": -211.51361083984375, "error_variance": 79.3671875},
    "wind_speed": {"speed": 0, "angle": 0, "compensation_theta": 0, "compensation_phi": 0,
                   "state_x": (0.05845191329717636, -0.8817280530929565, 0, 0, 305.5962829589844,
                               -236.80516052246094), "debug": Z3},
    "kalman_pressure": {"offset_pressure": 101580, "est_altitude": 0, "est_velocity": 0, "est_angle_pwm": 0,
                        "est_angle_pressure": 0, "est_us_offset": 0, "est_us_prediction": 0,
                        "est_cov_alt": 0.0005193915567360818, "est_cov_pwm": 0.6806257367134094,
                        "est_cov_velocity": 0.025059189647436142, "ground_effect": 1, "est_sum": 0,
                        "reject": 0, "u_multisinus": 0, "gaz_altitude": 0, "flag_multisinus": 0,
                        "flag_multisinus_start": 0},
    "hdvideo_stream": {"hdvideo_state": 0, "storage_fifo_nb_packets": 0, "storage_fifo_size": 0,
                       "usbkey_size": 0, "usbkey_freespace": 0, "frame_number": 0, "usbkey_remaining_time": 0},
    "wifi": {"link_quality": 1.0},
    "gps": {"latitude": 34.0905016, "longitude": -118.2766877, "elevation": 122.64, "hdop": 1,
            "data_available": 7, "zero_validated": 1, "wpt_validated": 0, "lat0": 34.0905016,
            "lon0": -118.2766877, "lat_fuse": 34.0904833, "lon_fuse": -118.2766982, "gps_state": 1,
            "x_traj": 0, "x_ref": 0, "y_traj": 0, "y_ref": 0, "theta_p": 0, "phi_p": 0, "theta_i": 0,
            "phi_i": 0, "theta_d": 0, "phi_d": 0, "vdop": 0, "pdop": 0, "speed": 0.10000000149011612,
            "last_frame_timestamp": 2409.591, "degree": 141.00999450683594, "degree_mag": 0,
            "ehpe": 8.260000228881836, "ehve": 0.429999977350235, "c_n0": 28, "nb_satellites": 9,
            "channels": (10, 26, 5, 21, 8, 27, 3, 17, 13, 18, 7, 32, 9, 23, 27, 9, 19, 19, 28, 29,
                         30, 26, 138, 0),
            "gps_plugged": 1, "ephemeris_status": 73, "vx_traj": 0, "vy_traj": 0, "firmware_status": 1},
}


@pytest.mark.parametrize("name", sorted(EXPECTED_OPTIONS))
def test_every_option_field(navdata, name):
    decoded = parse_navdata(navdata).option(name)
    assert decoded.keys() == EXPECTED_OPTIONS[name].keys()
    for key, expected in EXPECTED_OPTIONS[name].items():
        assert decoded[key] == pytest.approx(expected, rel=1e-9, abs=1e-12), key


def test_every_option_of_the_packet_is_decoded():
    packet = parse_navdata((DATA / "navdata.bin").read_bytes())
    assert sorted(packet.options) == list(range(1, 28))      # demo (0) is parsed on its own
    assert sorted(OPTION_TAGS) == sorted(EXPECTED_OPTIONS)
    assert all(OPTION_TAGS[name] in packet.options for name in EXPECTED_OPTIONS)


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
