"""The Parrot AR.Drone 2.0 backend: AT commands (UDP 5556), navdata (UDP 5554) and
PaVE-framed H.264 video (TCP 5555), with our own small client (see `drone` for why).

The codecs (`at`, `navdata`, `pave`) are pure; `ARDroneDrone` adds sockets and threads
(`video_link` its video thread's body); the video decodes through robots.video."""

from robots.ardrone.at import ATEncoder, Pcmd, at_comwdg, at_config, at_ctrl, at_pcmd, at_ref
from robots.ardrone.drone import ARDroneDrone
from robots.ardrone.navdata import (ControlState, DroneStateBits, NavdataDemo, NavdataError,
                                    NavdataPacket, build_navdata, parse_navdata)
from robots.ardrone.pave import PaVEFrame, PaVEHeader, PaVEReader, pave_frame
from robots.ardrone.url import from_url

__all__ = [
    "ARDroneDrone", "ATEncoder", "ControlState", "DroneStateBits", "NavdataDemo", "NavdataError",
    "NavdataPacket", "PaVEFrame", "PaVEHeader", "PaVEReader", "Pcmd", "at_comwdg", "at_config",
    "at_ctrl", "at_pcmd", "at_ref", "build_navdata", "from_url", "parse_navdata", "pave_frame",
]
