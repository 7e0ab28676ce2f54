"""The byte link every driver talks through: pyserial's ``serial_for_url`` with reconnect and backoff.

A driver never opens a port itself; it owns a :class:`SerialLink`, so the same driver code runs on a
device path (``/dev/ttyUSB0``), a pseudo-terminal made by an emulator, ``socket://host:port`` or
``loop://``. Failures are mapped onto three exceptions a driver can act on: :class:`DeviceTimeout`
(no reply in time), :class:`DeviceDisconnected` (the port went away) and :class:`ProtocolError`
(bytes arrived but do not form a valid message: checksum, framing, truncation).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import serial

log = logging.getLogger(__name__)

POLL_S = 0.01
"""Longest single blocking read, s: a deadline is overshot by at most this much."""


class DeviceError(RuntimeError):
    """Base of all device failures."""


class DeviceTimeout(DeviceError):
    """The device did not answer within the link's timeout."""


class DeviceDisconnected(DeviceError):
    """The port closed or vanished (cable pulled, emulator restarted)."""


class ProtocolError(DeviceError):
    """Bytes arrived but did not form a valid message (bad checksum, framing, truncated frame)."""


@dataclass
class LinkStats:
    """Counters a driver exposes so that faults are reported rather than hidden."""

    bytes_read: int = 0
    bytes_written: int = 0
    timeouts: int = 0
    reconnects: int = 0
    protocol_errors: int = 0
    discarded_bytes: int = 0


class SerialLink:
    """A reconnecting byte stream over ``serial.serial_for_url``.

    ``timeout_s`` bounds every read; :meth:`reconnect` retries ``reconnect_attempts`` times with
    exponential backoff from ``backoff_initial_s`` up to ``backoff_max_s`` seconds.
    """

    def __init__(
        self,
        url: str,
        baudrate: int = 115200,
        timeout_s: float = 0.5,
        reconnect_attempts: int = 8,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.url = url
        self.baudrate = baudrate
        self.timeout_s = timeout_s
        self.reconnect_attempts = reconnect_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.stats = LinkStats()
        self._port: serial.SerialBase | None = None
        self._pending = bytearray()

    @property
    def is_open(self) -> bool:
        return self._port is not None and self._port.is_open

    def open(self) -> None:
        try:
            # The port's own read timeout is a short poll interval, fixed once: changing it per read
            # would reconfigure the tty (a tcsetattr) on every call. Deadlines are kept by _fill.
            self._port = serial.serial_for_url(
                self.url, baudrate=self.baudrate, timeout=min(self.timeout_s, POLL_S), write_timeout=self.timeout_s
            )
        except (serial.SerialException, OSError) as exc:
            self._port = None
            raise DeviceDisconnected(f"cannot open {self.url}: {exc}") from exc
        self._pending.clear()

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except (serial.SerialException, OSError):
                log.debug("closing %s failed; it was already gone", self.url)
            self._port = None
        self._pending.clear()

    def reconnect(self) -> None:
        """Close and reopen the port, backing off exponentially between failed attempts."""
        self.close()
        delay = self.backoff_initial_s
        last: DeviceError | None = None
        for attempt in range(1, self.reconnect_attempts + 1):
            try:
                self.open()
                self.stats.reconnects += 1
                log.info("reconnected to %s after %d attempt(s)", self.url, attempt)
                return
            except DeviceDisconnected as exc:
                last = exc
                time.sleep(delay)
                delay = min(2 * delay, self.backoff_max_s)
        raise DeviceDisconnected(
            f"{self.url}: still unreachable after {self.reconnect_attempts} reconnect attempts ({last})"
        )

    def set_baudrate(self, baudrate: int) -> None:
        self.baudrate = baudrate
        if self._port is not None:
            self._port.baudrate = baudrate

    def _require(self) -> serial.SerialBase:
        if self._port is None:
            raise DeviceDisconnected(f"{self.url} is not open")
        return self._port

    def write(self, data: bytes) -> None:
        port = self._require()
        try:
            port.write(data)
            port.flush()
        except (serial.SerialException, OSError) as exc:
            raise DeviceDisconnected(f"{self.url}: write failed: {exc}") from exc
        self.stats.bytes_written += len(data)

    def _fill(self, deadline: float) -> bool:
        """Read whatever is available (at least one byte, or until ``deadline``); False on timeout."""
        port = self._require()
        while True:
            if deadline - time.monotonic() <= 0:
                return False
            try:
                chunk = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError) as exc:
                raise DeviceDisconnected(f"{self.url}: read failed: {exc}") from exc
            if chunk:
                self.stats.bytes_read += len(chunk)
                self._pending += chunk
                return True

    def read_until(self, terminator: bytes, max_bytes: int = 65536, timeout_s: float | None = None) -> bytes:
        """Bytes up to and including ``terminator``; :class:`DeviceTimeout` if it does not arrive."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            index = self._pending.find(terminator)
            if index >= 0:
                end = index + len(terminator)
                out = bytes(self._pending[:end])
                del self._pending[:end]
                return out
            if len(self._pending) > max_bytes:
                self.stats.discarded_bytes += len(self._pending)
                self._pending.clear()
                self.stats.protocol_errors += 1
                raise ProtocolError(f"{self.url}: no {terminator!r} within {max_bytes} bytes")
            if not self._fill(deadline):
                self.stats.timeouts += 1
                raise DeviceTimeout(f"{self.url}: no {terminator!r}-terminated reply within the timeout")

    def read_exact(self, n: int, timeout_s: float | None = None) -> bytes:
        """Exactly ``n`` bytes; :class:`DeviceTimeout` (and the partial bytes kept) if they do not come."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while len(self._pending) < n:
            if not self._fill(deadline):
                self.stats.timeouts += 1
                raise DeviceTimeout(f"{self.url}: got {len(self._pending)} of {n} bytes before the timeout")
        out = bytes(self._pending[:n])
        del self._pending[:n]
        return out

    def peek_available(self, timeout_s: float = 0.0) -> bytes:
        """Everything already received (waiting up to ``timeout_s`` for the first byte), not consumed."""
        if not self._pending:
            self._fill(time.monotonic() + max(timeout_s, 1e-4))
        return bytes(self._pending)

    def consume(self, n: int) -> None:
        del self._pending[:n]

    def unread(self, data: bytes) -> None:
        """Put bytes back in front of the input (a reader that read past a message boundary)."""
        self._pending[:0] = data

    def discard_input(self) -> None:
        """Drop buffered input (after a protocol error, before resending a command)."""
        self.stats.discarded_bytes += len(self._pending)
        self._pending.clear()
        port = self._require()
        try:
            port.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise DeviceDisconnected(f"{self.url}: {exc}") from exc


def open_link(driver: Any, baudrate: int | None = None) -> SerialLink:
    """Open the reconnecting link of a driver from its ``url``, ``timeout_s`` and backoff settings.

    Every driver keeps these under the same attribute names (its config parameters); ``baudrate``
    defaults to the driver's own ``baudrate`` attribute, or 115200 where it has none.
    """
    if not driver.url:
        raise ValueError("device.url is empty: give a serial port, a socket:// URL or an emulator's pty")
    link = SerialLink(
        driver.url,
        baudrate=baudrate or getattr(driver, "baudrate", 115200),
        timeout_s=driver.timeout_s,
        reconnect_attempts=driver.reconnect_attempts,
        backoff_initial_s=driver.backoff_initial_s,
        backoff_max_s=driver.backoff_max_s,
    )
    link.open()
    return link
