"""The bundled AR.Drone 2.0's camera, speed model and controllers as tests use them: read
from its profile (robots/platforms/ardrone2.yaml), never copied out of it."""

from __future__ import annotations

from control import ControllerGains, make_controller
from robots.profiles import load_profile

ARDRONE2 = load_profile("ardrone2")
CAMERA = ARDRONE2.camera
SPEED = ARDRONE2.speed_model()
# What the unit tests of control centre on: the frame's centre (320, 180), as the paper did.
CENTRE = CAMERA.image_centre
CAMERA_AT = {"focal_px": CAMERA.fx, "centre": CENTRE}


def controller(name: str, **overrides):
    """make_controller(name) for the AR.Drone's camera, centred on the image centre."""
    return make_controller(name, **{**CAMERA_AT, **overrides})


def paper_gains() -> ControllerGains:
    return ControllerGains.paper(**CAMERA_AT)


def improved_gains() -> ControllerGains:
    return ControllerGains.improved(**CAMERA_AT)
