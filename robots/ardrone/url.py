"""`ardrone2://HOST[?at_port=N&navdata_port=N&video_port=N&control_port=N]` -> ARDroneDrone."""

from __future__ import annotations

from urllib.parse import urlsplit

from robots.ardrone.drone import URL_SCHEME, ARDroneDrone
from robots.clock import WallClock
from robots.profiles import PlatformProfile


def from_url(url: str, clock: WallClock, *, profile: PlatformProfile | None = None) -> ARDroneDrone:
    """`ardrone2://HOST[?at_port=N&navdata_port=N&video_port=N&control_port=N]` -> an unconnected drone."""
    parts = urlsplit(url)
    if parts.scheme != URL_SCHEME:
        raise ValueError(f"an AR.Drone URL starts with {URL_SCHEME}://, got {url!r}.")
    try:
        port_in_netloc = parts.port
    except ValueError:
        raise ValueError(f"the address in {url!r} is not a host name or an IP address.") from None
    if port_in_netloc is not None:
        raise ValueError(f"give ports as ?at_port=, ?navdata_port= or ?video_port=, not HOST:PORT, in {url!r}.")
    if not parts.hostname:
        raise ValueError(f"the AR.Drone URL {url!r} has no host; the drone's address is required.")
    if parts.path not in ("", "/") or parts.fragment or parts.username or parts.password:
        raise ValueError(f"an AR.Drone URL is ardrone2://HOST[?at_port=..&navdata_port=..&video_port=..&control_port=..], "
                         f"got {url!r}.")
    ports: dict[str, int] = {}
    for item in parts.query.split("&") if parts.query else []:
        key, equals, value = item.partition("=")
        if not equals:
            raise ValueError(f"the AR.Drone URL parameter {item!r} has no value (expected NAME=PORT).")
        if key not in ("at_port", "navdata_port", "video_port", "control_port"):
            raise ValueError(f"unknown AR.Drone URL parameter {key!r} (expected at_port, navdata_port, "
                             f"video_port or control_port).")
        if key in ports:
            raise ValueError(f"the AR.Drone URL parameter {key} is given twice.")
        if not value.isdigit() or not 1 <= int(value) <= 65535:
            raise ValueError(f"{key} must be a port number from 1 to 65535, got {value!r}.")
        ports[key] = int(value)
    return ARDroneDrone(parts.hostname, clock=clock, profile=profile, **ports)
