"""The navdata options other than demo, decoded field by field.

Layouts after ARDroneLib's navdata_common.h as node-ar-drone's parseNavdata reads them
(little-endian, packed); node-ar-drone's test/unit/navdata states the values it expects of
a packet captured from a real AR.Drone 2.0 (tests/data/ardrone2/navdata.bin), and our
tests expect the same. A field `name:3f` is three float32s (a tuple); one without a count is
a single value. Firmware may append fields to an option: bytes after the layout are ignored.
"""

from __future__ import annotations

import struct

from robots.ardrone.errors import NavdataError

# tag -> (option name, "field:code[count] ..."); codes are the struct module's.
_SPECS: dict[int, tuple[str, str]] = {
    1: ("time", "time:I"),
    2: ("raw_measures", "accelerometers:3H gyroscopes:3h gyroscopes_110:2h battery_mv:I "
                        "us_echo_start:H us_echo_end:H us_echo_association:H us_echo_distance:H "
                        "us_curve_time:H us_curve_value:H us_curve_ref:H echo_flag_ini:H echo_num:H "
                        "echo_sum:I alt_temp_mm:i"),
    3: ("phys_measures", "accelerometer_temp_k:f gyroscope_temp:H accelerometers:3f gyroscopes:3f "
                         "alim_3v3:I vref_epson:I vref_idg:I"),
    4: ("gyros_offsets", "x:f y:f z:f"),
    5: ("euler_angles", "theta:f phi:f"),
    6: ("references", "theta:i phi:i theta_i:i phi_i:i pitch:i roll:i yaw:i psi:i vx:f vy:f "
                      "theta_mod:f phi_mod:f k_vx:f k_vy:f k_mode:I ui_time:f ui_theta:f ui_phi:f "
                      "ui_psi:f ui_psi_accuracy:f ui_seq:i"),
    7: ("trims", "angular_rates_r:f euler_theta:f euler_phi:f"),
    8: ("rc_references", "pitch:i roll:i yaw:i gaz:i ag:i"),
    9: ("pwm", "motors:4B sat_motors:4B gaz_feed_forward:f gaz_altitude:f altitude_integral:f vz_ref:f "
               "u_pitch:i u_roll:i u_yaw:i yaw_u_i:f u_pitch_planif:i u_roll_planif:i u_yaw_planif:i "
               "u_gaz_planif:f motor_currents:4H altitude_prop:f altitude_der:f"),
    10: ("altitude", "vision:i velocity:f ref:i raw:i observer_acceleration:f observer_altitude:f "
                     "observer_x:3f observer_state:I estimated_vb:2f estimated_state:I"),
    11: ("vision_raw", "tx:f ty:f tz:f"),
    12: ("vision_of", "dx:5f dy:5f"),
    13: ("vision", "state:I misc:i phi_trim:f phi_ref_prop:f theta_trim:f theta_ref_prop:f "
                   "new_raw_picture:i capture_theta:f capture_phi:f capture_psi:f capture_altitude:i "
                   "capture_time:I body_v:3f delta_phi:f delta_theta:f delta_psi:f gold_defined:I "
                   "gold_reset:I gold_x:f gold_y:f"),
    14: ("vision_perf", "szo:f corners:f compute:f tracking:f trans:f update:f custom:20f"),
    15: ("trackers_send", "locked:30i points:60i"),
    16: ("vision_detect", "nb_detected:I type:4I xc:4I yc:4I width:4I height:4I dist:4I "
                          "orientation_angle:4f rotation:36f translation:12f camera_source:4I"),
    17: ("watchdog", "watchdog:I"),
    18: ("adc_data_frame", "version:I data_frame:32B"),
    19: ("video_stream", "quant:B frame_size:I frame_number:I atcmd_sequence:I atcmd_mean_gap:I "
                         "atcmd_var_gap:f atcmd_quality:I bitrate_out:I bitrate_desired:I data:5i "
                         "tcp_queue_level:I fifo_queue_level:I"),
    20: ("games", "double_tap_counter:I finish_line_counter:I"),
    21: ("pressure_raw", "up:i ut:h temperature:i pressure:i"),
    22: ("magneto", "mx:h my:h mz:h raw:3f rectified:3f offset:3f heading_unwrapped:f "
                    "heading_gyro_unwrapped:f heading_fusion_unwrapped:f ok:B state:I radius:f "
                    "error_mean:f error_variance:f"),
    23: ("wind_speed", "speed:f angle:f compensation_theta:f compensation_phi:f state_x:6f debug:3f"),
    24: ("kalman_pressure", "offset_pressure:f est_altitude:f est_velocity:f est_angle_pwm:f "
                            "est_angle_pressure:f est_us_offset:f est_us_prediction:f est_cov_alt:f "
                            "est_cov_pwm:f est_cov_velocity:f ground_effect:B est_sum:f reject:B "
                            "u_multisinus:f gaz_altitude:f flag_multisinus:B flag_multisinus_start:B"),
    25: ("hdvideo_stream", "hdvideo_state:I storage_fifo_nb_packets:I storage_fifo_size:I usbkey_size:I "
                           "usbkey_freespace:I frame_number:I usbkey_remaining_time:I"),
    26: ("wifi", "link_quality:f"),
    27: ("gps", "latitude:d longitude:d elevation:d hdop:d data_available:i zero_validated:i "
                "wpt_validated:i lat0:d lon0:d lat_fuse:d lon_fuse:d gps_state:I x_traj:f x_ref:f "
                "y_traj:f y_ref:f theta_p:f phi_p:f theta_i:f phi_i:f theta_d:f phi_d:f vdop:d pdop:d "
                "speed:f last_frame_timestamp:I degree:f degree_mag:f ehpe:f ehve:f c_n0:f "
                "nb_satellites:I channels:24B gps_plugged:i ephemeris_status:I vx_traj:f vy_traj:f "
                "firmware_status:I"),
}
# Fields in the drone's time format: 11 bits of seconds, 21 of microseconds (-> ms).
_DRONE_TIME = {("time", "time"), ("vision", "capture_time"), ("gps", "last_frame_timestamp")}


def _layout(spec: str) -> tuple[struct.Struct, tuple[tuple[str, int], ...]]:
    fields, codes = [], "<"
    for item in spec.split():
        name, _, code = item.partition(":")
        count = int(code[:-1]) if len(code) > 1 else 1
        fields.append((name, count))
        codes += code
    return struct.Struct(codes), tuple(fields)


OPTION_LAYOUTS = {tag: (name, *_layout(spec)) for tag, (name, spec) in _SPECS.items()}
OPTION_TAGS = {name: tag for tag, (name, _, _) in OPTION_LAYOUTS.items()}


def drone_time_ms(raw: int) -> float:
    """The drone's time format (11 bits of seconds, 21 of microseconds) in milliseconds."""
    return (raw >> 21) * 1000 + (raw & 0x1FFFFF) / 1000


def option_fields(tag: int, payload: bytes) -> dict[str, float | tuple]:
    """Decode one option's payload. Drone times become milliseconds; `wifi.link_quality` is
    1 - the float sent (node-ar-drone, after Parrot's iPhone client), so 1 is the best."""
    name, layout, fields = OPTION_LAYOUTS[tag]
    if len(payload) < layout.size:
        raise NavdataError(f"option {name} is {len(payload)} bytes, expected at least {layout.size}")
    values = iter(layout.unpack_from(payload))
    decoded: dict[str, float | tuple] = {}
    for field, count in fields:
        decoded[field] = next(values) if count == 1 else tuple(next(values) for _ in range(count))
        if (name, field) in _DRONE_TIME:
            decoded[field] = drone_time_ms(int(decoded[field]))
    if name == "wifi":
        decoded["link_quality"] = 1.0 - decoded["link_quality"]
    return decoded
