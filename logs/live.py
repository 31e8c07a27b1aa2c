"""The live view's front door: foxglove-sdk's WebSocket server behind an Origin check.

Any web page open in a browser on this machine may open a WebSocket to 127.0.0.1; the
browser sends the page's origin in the `Origin` header and leaves it to the server to
refuse. foxglove-sdk 0.30's `start_server` has no hook for that (no origin option, and its
ServerListener hears of subscriptions, not of connections), so `live_server` puts a small
gate in front of it:

    Foxglove app --ws://HOST:PORT--> gate (checks Origin) --wss://127.0.0.1:<free port>--> SDK server

The gate (asyncio on its own thread) reads the HTTP upgrade request, answers 403 to an
origin not allowed, and relays an allowed connection byte for byte to the SDK's server,
which listens on a free loopback port. That inner port must not be a back door a page
can find by scanning ports: the SDK serves it with TLS on a certificate made for this run
(by the `openssl` command), which the gate alone trusts; a browser's wss:// to it fails
its certificate check, and a plain ws:// fails the TLS handshake. Without `openssl` the
inner port is plain WebSocket, and a warning says so.

`check_live_port` answers early (before a flight) whether HOST:PORT can be listened on."""

from __future__ import annotations

import asyncio
import errno
import logging
import os
import socket
import ssl
import subprocess
import threading
import warnings
from collections.abc import Iterable
from typing import Any

import foxglove
from foxglove import Context
from robots.errors import CosearchError

LIVE_HOST = "127.0.0.1"
LIVE_PORT = 8765
# Who may connect without being asked for (a browser always sends Origin; other clients
# do not): the Foxglove web app, and the desktop app, an Electron page loaded from file://.
# "null" is not among them: a sandboxed iframe on any web site sends Origin: null.
DEFAULT_ORIGINS = ("https://app.foxglove.dev", "file://")
ORIGINS_ENV = "COSEARCH_LIVE_ORIGINS"
MAX_HANDSHAKE_BYTES = 16 * 1024     # an upgrade request is a few hundred bytes
HANDSHAKE_TIMEOUT_S = 10.0          # a client that connects and says nothing is dropped
_CHUNK = 64 * 1024
_CLOSE_TIMEOUT_S = 1.0              # for a relayed connection's goodbye when it ends
_log = logging.getLogger("cosearch.live")


class LiveViewError(CosearchError, RuntimeError):
    """The live view cannot listen where asked; the message is one sentence for the user."""


def check_live_port(host: str = LIVE_HOST, port: int = LIVE_PORT) -> None:
    """LiveViewError, one sentence naming `host`:`port`, unless a listening socket can be
    opened there now (it is closed again at once). Call it before a mission starts, so that
    a taken port stops `cosearch run --live` before take-off instead of after the log was
    created. The server binds again when it starts, so a port taken in between still fails
    there, with the same LiveViewError."""
    _listener(host, port).close()


def allowed_origins(extra: Iterable[str] = ()) -> frozenset[str]:
    """DEFAULT_ORIGINS, the comma-separated origins in the COSEARCH_LIVE_ORIGINS environment
    variable, and `extra`; compared lower-case, without a trailing slash."""
    listed = [*DEFAULT_ORIGINS, *os.environ.get(ORIGINS_ENV, "").split(","), *extra]
    return frozenset(_normal(o) for o in listed if o.strip())


def live_server(host: str = LIVE_HOST, port: int = LIVE_PORT, *, context: Context | None = None,
                origins: Iterable[str] = ()) -> "LiveServer":
    """foxglove-sdk's WebSocket server on `context` (a recorder's, so the same channels
    stream live), reached through an Origin check on `host`:`port`, loopback unless told
    otherwise; port 0 picks a free port. Returns a LiveServer: `.port` is the bound port,
    `.stop()` stops it. LiveViewError (one sentence) when `host`:`port` cannot be listened on.

    Allowed without asking: clients that send no Origin (not a browser), and the origins
    https://app.foxglove.dev (the Foxglove web app) and file:// (its desktop app). Any other
    origin gets HTTP 403 and is named once in a logged warning (logger `cosearch.live`, which
    says how to allow it). To allow more, pass `origins`, or
    set COSEARCH_LIVE_ORIGINS to a comma-separated list before starting cosearch, e.g.
    COSEARCH_LIVE_ORIGINS=http://localhost:8080,null (null is what a desktop app loading
    its page some other way may send; so does a sandboxed iframe on any web site)."""
    listener = _listener(host, port)
    try:
        tls = _self_signed_certificate()
        if tls is None:
            warnings.warn("the live view's inner WebSocket port has no TLS (the openssl command was not found or "
                          "failed), so a web page that finds that port can read the stream", RuntimeWarning,
                          stacklevel=2)
        backend = foxglove.start_server(name="cosearch", host="127.0.0.1", port=0, context=context,
                                        **({"tls_cert": tls[0], "tls_key": tls[1]} if tls else {}))
    except BaseException:
        listener.close()
        raise
    return LiveServer(listener, backend, tls[0] if tls else None, allowed_origins(origins))


class LiveServer:
    """The gate in front of a running foxglove WebSocketServer (`backend`): accepts on
    `listener`, refuses an Origin not in `origins`, relays the rest to the backend (over
    TLS when `backend_cert`, the PEM certificate it serves, is given)."""

    def __init__(self, listener: socket.socket, backend: Any, backend_cert: bytes | None,
                 origins: frozenset[str]) -> None:
        self.backend = backend
        self.origins = origins
        self.host: str = listener.getsockname()[0]     # the address it listens on, as bound
        self.port: int = listener.getsockname()[1]
        self._listener = listener
        self._tls: ssl.SSLContext | None = None
        if backend_cert is not None:
            # Trust exactly this run's certificate (and nothing else); it names no host.
            self._tls = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
            self._tls.check_hostname = False
            self._tls.verify_mode = ssl.CERT_REQUIRED
            self._tls.load_verify_locations(cadata=backend_cert.decode("ascii"))
        self._refused_seen: set[str] = set()
        self._loop = asyncio.new_event_loop()
        self._stopping: asyncio.Event | None = None
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cosearch-live-gate", daemon=True)
        self._stopped = False
        self._thread.start()
        self._started.wait(5.0)

    def stop(self) -> None:
        """Stop accepting, drop the relayed connections and stop the backend. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        try:
            if self._thread.is_alive() and self._stopping is not None:
                self._loop.call_soon_threadsafe(self._stopping.set)
                self._thread.join(5.0)
        finally:
            self._listener.close()
            self.backend.stop()

    # The event loop's thread ----------------------------------------------------------------
    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._serve())
        finally:
            self._started.set()      # also when serving failed: the constructor stops waiting
            self._loop.close()

    async def _serve(self) -> None:
        self._stopping = asyncio.Event()
        server = await asyncio.start_server(self._connection, sock=self._listener, limit=MAX_HANDSHAKE_BYTES)
        self._started.set()
        try:
            await self._stopping.wait()
        finally:
            server.close()
            current = asyncio.current_task()
            tasks = [t for t in asyncio.all_tasks() if t is not current]
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await asyncio.sleep(0)       # let the closed transports finish before the loop closes

    async def _connection(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            await self._relay(reader, writer)
        except asyncio.CancelledError:
            # stop(): the sockets are closed by now; ending quietly, since Python 3.11's
            # StreamReaderProtocol reports a cancelled connection handler as an error.
            pass

    async def _relay(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Check the upgrade request on `writer`'s connection, then refuse it or relay it."""
        upstream: asyncio.StreamWriter | None = None
        try:
            try:
                request = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HANDSHAKE_TIMEOUT_S)
            except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, asyncio.TimeoutError, ConnectionError):
                return
            refusal = self._refusal(request)
            if refusal is not None:
                await _answer(writer, 403, "Forbidden", refusal)
                return
            try:
                up_reader, upstream = await asyncio.open_connection(
                    "127.0.0.1", self.backend.port, limit=_CHUNK,
                    **({"ssl": self._tls, "ssl_shutdown_timeout": _CLOSE_TIMEOUT_S} if self._tls else {}))
            except (OSError, ssl.SSLError) as exc:
                await _answer(writer, 502, "Bad Gateway", f"the live view's server is not answering ({exc})")
                return
            upstream.write(request)
            pumps = [asyncio.create_task(_pump(reader, upstream)), asyncio.create_task(_pump(up_reader, writer))]
            try:
                await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for pump in pumps:
                    pump.cancel()
        finally:
            ends = [end for end in (writer, upstream) if end is not None]
            for end in ends:
                end.close()
            # Wait for the sockets to be closed (TLS says goodbye first), so that none is left
            # to the garbage collector; a peer that does not answer is cut off.
            for end in ends:
                try:
                    await asyncio.wait_for(end.wait_closed(), _CLOSE_TIMEOUT_S)
                except (asyncio.TimeoutError, OSError, ssl.SSLError):
                    end.transport.abort()

    def _refusal(self, request: bytes) -> str | None:
        """Why the upgrade request `request` is refused, or None to let it through."""
        lines = request.decode("latin-1").split("\r\n")[1:]
        given = [line.split(":", 1)[1].strip() for line in lines if line.split(":", 1)[0].strip().lower() == "origin"]
        if not given:
            return None          # not a browser: browsers always send Origin with a WebSocket
        if len(given) > 1:
            return "more than one Origin header"
        origin = _normal(given[0])
        if origin in self.origins:
            return None
        if origin not in self._refused_seen:
            self._refused_seen.add(origin)
            _log.warning("cosearch: live view: refused a connection from the web page origin %r (to allow it, "
                         "set %s=%s)", given[0][:200], ORIGINS_ENV, given[0][:200])
        return f"origin {given[0][:200]!r} is not allowed to watch this live view"


async def _answer(writer: asyncio.StreamWriter, code: int, reason: str, text: str) -> None:
    body = (text + "\n").encode("utf-8", "replace")
    writer.write(f"HTTP/1.1 {code} {reason}\r\nContent-Type: text/plain; charset=utf-8\r\n"
                 f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n".encode("ascii") + body)
    try:
        await writer.drain()
    except ConnectionError:
        pass


async def _pump(source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
    """Copy `source` to `sink` until either end closes; drain() keeps a slow client from
    piling the stream up in memory here (the SDK's own per-client backlog drops instead)."""
    try:
        while data := await source.read(_CHUNK):
            sink.write(data)
            await sink.drain()
    except (ConnectionError, ssl.SSLError, OSError):
        pass


def _normal(origin: str) -> str:
    """An origin as compared: lower-case, no trailing slash (but file:// keeps its two)."""
    origin = origin.strip().lower()
    return origin if origin == "file://" else origin.rstrip("/")


def _listener(host: str, port: int) -> socket.socket:
    """A listening socket on `host`:`port` (SO_REUSEADDR, as any server sets it), or
    LiveViewError with one sentence."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        return socket.create_server((host, port), family=family)
    except OSError as exc:
        where = f"[{host}]:{port}" if family == socket.AF_INET6 else f"{host}:{port}"
        if exc.errno == errno.EADDRINUSE:
            raise LiveViewError(f"{where} is already in use (another `cosearch run --live` or a Foxglove bridge is "
                                "listening there); stop it and try again") from None
        if exc.errno == errno.EACCES:
            raise LiveViewError(f"{where}: not allowed to listen there (a port below 1024 needs privileges)") from None
        if isinstance(exc, socket.gaierror) or exc.errno == errno.EADDRNOTAVAIL:
            raise LiveViewError(f"{where}: {host} is not an address of this machine") from None
        raise LiveViewError(f"{where}: cannot listen there ({exc.strerror or exc})") from None
    except OverflowError:
        raise LiveViewError(f"{host}:{port}: expected a port in 0-65535") from None


def _self_signed_certificate() -> tuple[bytes, bytes] | None:
    """(certificate, PKCS#8 key), PEM, made now for this run by `openssl req -x509`; None
    when openssl is missing or fails. The key stays in this process's memory."""
    try:
        made = subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                               "-nodes", "-keyout", "-", "-out", "-", "-subj", "/CN=cosearch live view",
                               "-days", "7"], capture_output=True, timeout=20, check=True, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError):
        return None
    text = made.stdout
    key_start, key_end = text.find(b"-----BEGIN PRIVATE KEY-----"), text.find(b"-----END PRIVATE KEY-----")
    cert_start, cert_end = text.find(b"-----BEGIN CERTIFICATE-----"), text.find(b"-----END CERTIFICATE-----")
    if min(key_start, key_end, cert_start, cert_end) < 0:
        return None
    return (text[cert_start:cert_end + len(b"-----END CERTIFICATE-----")] + b"\n",
            text[key_start:key_end + len(b"-----END PRIVATE KEY-----")] + b"\n")
