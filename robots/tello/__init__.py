"""Ryze/DJI Tello EDU over its SDK 3.0 text protocol, as a `Drone` (robots/tello/drone.py).

state.py parses the state string and does the unit/frame arithmetic; commands.py keeps the
answered commands in order; drone.py owns the sockets and threads; url.py reads tello://."""

from robots.tello.drone import TelloDrone
from robots.tello.state import (TelloState, TelloStateError, altitude_m, body_velocity, navdata_from_state,
                                parse_state, rc_command)
from robots.tello.url import from_url

__all__ = ["TelloDrone", "TelloState", "TelloStateError", "altitude_m", "body_velocity", "from_url",
           "navdata_from_state", "parse_state", "rc_command"]
