"""A MAVLink 2 endpoint over pymavlink: connection URLs, a thread-safe send, a tap on every message, faults.

URLs: ``mavlink://HOST:PORT`` is a UDP peer we send to first (``udpout:``; PX4's offboard port
14540 and our SITL's ``--listen udp:HOST:PORT`` both answer the sender); ``udp:HOST:PORT`` listens
(``udpin:``); any other pymavlink connection string passes through (``udpin:``, ``udpout:``,
``tcp:HOST:PORT``, ``tcpin:``), and a serial device is ``/dev/ttyACM0:921600`` or
``/dev/ttyACM0,921600`` (device and baud rate).

The tap is called with ``(direction, msg, raw_bytes)`` for every message sent (``out``) and
received (``in``): the flight recorder logs them all. Faults (the SITL's ``--loss``, ``--latency``,
``--cut-at``) act on this endpoint, both ways, so the peer sees a lossy, late or dead link.
"""

from __future__ import annotations

import heapq
import os
import threading
import time
from collections.abc import Callable

import numpy as np
from pydantic import Field

from tasks.config_io import Section

os.environ.setdefault("MAVLINK20", "1")  # pymavlink picks the wire protocol when mavutil is imported

__all__ = ["LinkFaults", "Link", "connection_args", "mavutil"]

from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")  # PX4 speaks the common dialect


class LinkFaults(Section):
    loss: float = Field(0.0, ge=0.0, lt=1.0)
    """Probability that a message (either way) is dropped."""
    latency_s: float = Field(0.0, ge=0.0)
    """Delay added to every message (either way), wall seconds."""
    cut_at_s: float | None = Field(None, ge=0.0)
    """From this time on (the endpoint's clock, seconds) nothing passes either way: a cut link."""
    seed: int = 0
    """Seed of the loss draws."""


def connection_args(url: str) -> tuple[str, dict]:
    """(pymavlink device string, keyword arguments) of a connection URL (module docstring); ValueError if bad."""
    url = url.strip()
    if url.startswith("mavlink://"):
        host, _, port = url[len("mavlink://"):].rstrip("/").rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"'{url}': expected mavlink://HOST:PORT")
        return f"udpout:{host}:{port}", {}
    if url.startswith("udp:"):
        return "udpin:" + url[4:], {}
    if url.startswith(("udpin:", "udpout:", "tcp:", "tcpin:", "udpbcast:")):
        return url, {}
    if url.startswith("/dev/") or url.upper().startswith("COM"):
        for sep in (",", ":"):
            dev, s, baud = url.rpartition(sep)
            if s and baud.isdigit():
                return dev, {"baud": int(baud)}
        return url, {"baud": 57600}
    raise ValueError(f"'{url}': not a MAVLink connection (mavlink://HOST:PORT, udp:, udpin:, udpout:, tcp:, "
                     "or a serial device DEVICE:BAUD)")


class Link:
    """One MAVLink endpoint: ``send`` from any thread, ``recv`` from one reader thread."""

    def __init__(self, url: str, *, source_system: int, source_component: int,
                 tap: Callable[[str, object, bytes], None] | None = None, faults: LinkFaults | None = None,
                 clock: Callable[[], float] = time.monotonic):
        device, kw = connection_args(url)
        self.url = url
        self.conn = mavutil.mavlink_connection(device, source_system=source_system,
                                               source_component=source_component, autoreconnect=True, **kw)
        self.mav = self.conn.mav
        """The encoder: ``link.mav.heartbeat_encode(...)`` builds a message for ``send``."""
        self.tap = tap
        self.faults = faults or LinkFaults()
        self.clock = clock
        self._rng = np.random.default_rng(self.faults.seed)
        self._lock = threading.Lock()
        self._out: list = []  # (due wall time, seq, msg) when latency is set
        self._in: list = []
        self._seq = 0
        self.n_sent = self.n_recv = self.n_dropped = 0

    def _blocked(self) -> bool:
        f = self.faults
        if f.cut_at_s is not None and self.clock() >= f.cut_at_s:
            return True
        return f.loss > 0 and self._rng.random() < f.loss

    def send(self, msg) -> None:
        """Send one message built with ``self.mav.<name>_encode`` (or delay/drop it, per the faults)."""
        with self._lock:
            if self._blocked():
                self.n_dropped += 1
                return
            if self.faults.latency_s > 0:
                self._seq += 1
                heapq.heappush(self._out, (time.monotonic() + self.faults.latency_s, self._seq, msg))
                self._flush_out()
                return
            self._send_now(msg)

    def _send_now(self, msg) -> None:
        self.mav.send(msg)
        self.n_sent += 1
        if self.tap is not None:
            self.tap("out", msg, bytes(msg.get_msgbuf()))

    def _flush_out(self) -> None:
        now = time.monotonic()
        while self._out and self._out[0][0] <= now:
            self._send_now(heapq.heappop(self._out)[2])

    def pump(self) -> None:
        """Send what the added latency has held back and is now due (the reader calls it)."""
        if self._out:
            with self._lock:
                self._flush_out()

    def recv(self, timeout: float = 0.0):
        """The next message that passed the faults, or None after ``timeout`` wall seconds."""
        end = time.monotonic() + timeout
        while True:
            self.pump()
            if self._in and self._in[0][0] <= time.monotonic():
                return self._deliver(heapq.heappop(self._in)[2])
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                if time.monotonic() >= end:
                    return None
                time.sleep(0.0005)
                continue
            if msg.get_type() == "BAD_DATA":
                continue
            with self._lock:
                blocked = self._blocked()
            if blocked:
                self.n_dropped += 1
                continue
            if self.faults.latency_s > 0:
                self._seq += 1
                heapq.heappush(self._in, (time.monotonic() + self.faults.latency_s, self._seq, msg))
                continue
            return self._deliver(msg)

    def _deliver(self, msg):
        self.n_recv += 1
        if self.tap is not None:
            self.tap("in", msg, bytes(msg.get_msgbuf()))
        return msg

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass
