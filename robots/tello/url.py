"""`tello://HOST[?command_port=N&state_port=N&video_port=N&local_command_port=N]` -> TelloDrone."""

from __future__ import annotations

from urllib.parse import parse_qsl, urlsplit

from robots.clock import WallClock
from robots.profiles import PlatformProfile
from robots.tello.drone import TelloDrone

_URL_PORTS = ("command_port", "state_port", "video_port", "local_command_port")


def from_url(url: str, clock: WallClock, *, profile: PlatformProfile | None = None) -> TelloDrone:
    """A TelloDrone from `tello://HOST[?command_port=N&state_port=N&video_port=N&local_command_port=N]`."""
    parts = urlsplit(url)
    if parts.scheme != "tello":
        raise ValueError(f"expected a tello://HOST URL, got scheme {parts.scheme or 'none'!r} in {url!r}")
    netloc = parts.netloc
    if "@" in netloc:
        raise ValueError(f"tello URL {url!r} has a user part; give only tello://HOST")
    if netloc.startswith("["):
        raise ValueError(f"tello URL {url!r} has an IPv6 host; the Tello speaks IPv4 only")
    if ":" in netloc:
        raise ValueError(f"tello URL {url!r} puts a port in the host part; give ports as query "
                         f"parameters, e.g. tello://HOST?command_port=8889")
    host = parts.hostname
    if not host:
        raise ValueError(f"tello URL {url!r} names no host; write tello://HOST with the drone's address")
    if parts.path not in ("", "/"):
        raise ValueError(f"tello URL {url!r} has a path {parts.path!r}; the form is "
                         f"tello://HOST[?command_port=N&state_port=N&video_port=N&local_command_port=N]")
    if parts.fragment:
        raise ValueError(f"tello URL {url!r} has a fragment #{parts.fragment}; remove it")
    ports: dict[str, int] = {}
    try:
        query = parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError:
        raise ValueError(f"tello URL {url!r} has a malformed query {parts.query!r}; "
                         f"use key=value pairs joined by &") from None
    for key, value in query:
        if key not in _URL_PORTS:
            raise ValueError(f"tello URL parameter {key!r} is unknown (expected "
                             f"{', '.join(_URL_PORTS)})")
        if key in ports:
            raise ValueError(f"tello URL parameter {key!r} is given twice")
        if not value.isdigit() or not (0 if key == "local_command_port" else 1) <= int(value) < 65536:
            raise ValueError(f"tello URL parameter {key} must be a port number 1..65535, got {value!r}")
        ports[key] = int(value)
    return TelloDrone(host, clock=clock, profile=profile, **ports)
