"""The byte link every driver talks through: pyserial's ``serial_for_url`` with reconnect and backoff.

A driver never opens a port itself; it owns a :class:`SerialLink`, so the same driver code runs on a
device path (``/dev/ttyUSB0``), a pseudo-terminal made by an emulator, ``socket://host:port`` or
``loop://``. Failures are mapped onto three exceptions a driver can act on: :class:`DeviceTimeout`
(no reply in time), :class:`DeviceDisconnected` (the port went away) and :class:`ProtocolError`
(bytes arrived but do not form a valid message: checksum, framing, truncation).

Every driver inherits the same link parameters (:class:`LinkParameters`, so a config gives them as
flat keys) and repeats a failed exchange with its device the same way (:func:`with_retries`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Annotated, TypeVar

import serial

from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared

try:
    from termios import error as TermiosError
except ImportError:  # not POSIX: no tty calls, so nothing raises it
    TermiosError = OSError

log = logging.getLogger(__name__)

T = TypeVar("T")

# A vanished pty or tty raises termios.error (not an OSError) from pyserial's flush and tcsetattr calls.
PORT_ERRORS = (serial.SerialException, OSError, TermiosError)
POLL_S = 0.01
"""Longest single blocking read, s: a deadline is overshot by at most this much."""

SETTLE_S = 0.02
"""Longest wait for the rest of a damaged reply before the input is dropped, s (at most the link's timeout)."""


class DeviceError(RuntimeError):
    """Base of all device failures."""


class DeviceTimeout(DeviceError):
    """The device did not answer within the link's timeout."""


class DeviceDisconnected(DeviceError):
    """The port closed or vanished (cable pulled, emulator restarted)."""


class ProtocolError(DeviceError):
    """Bytes arrived but did not form a valid message (bad checksum, framing, truncated frame)."""


@declared
class LinkParameters:
    """Where a driver's device is and how hard the driver tries to reach it: the parameters every driver inherits.

    A config gives them as flat keys of the device node (``url: /dev/ttyUSB0``, ``timeout_s: 0.5``, ...)
    next to the driver's own; values that cannot work are refused before the run, naming the parameter.
    :attr:`settings` is their frozen value, which :func:`open_link` takes.
    """

    url: Annotated[str, Doc("pyserial URL: a port, socket://host:port, loop:// or an emulator's pty")] = ""
    """Empty: not given (an experiment that can start the emulator does so)."""
    timeout_s: Annotated[float, Gt(0), Unit("s"), Doc("longest wait for one reply")] = 0.5
    """A device that first integrates or moves adds that time."""
    retries: Annotated[int, Ge(0), Doc("resends of a command whose reply was damaged or missing")] = 3
    reconnect_attempts: Annotated[int, Ge(0), Doc("tries to reopen a lost port; 0 never reopens it")] = 8
    backoff_initial_s: Annotated[float, Ge(0), Unit("s"), Doc("wait after the first failed reopen, doubled")] = 0.05
    backoff_max_s: Annotated[float, Ge(0), Unit("s"), Doc("longest wait between reopens")] = 1.0

    def check_relations(self) -> None:
        if self.backoff_max_s < self.backoff_initial_s:
            raise ValueError(
                f"backoff_max_s must be >= backoff_initial_s ({self.backoff_initial_s} s), got {self.backoff_max_s}"
            )

    @property
    def settings(self) -> LinkSettings:
        """The link parameters as a :class:`LinkSettings` value."""
        return LinkSettings(**{f.name: getattr(self, f.name) for f in fields(LinkParameters)})


# dataclasses refuse a frozen class that inherits a non-frozen one (and the reverse), so the frozen value
# cannot subclass the group the drivers inherit; it is made from the group's fields (plain defaults, no
# factories), so that their types, bounds, units, descriptions, defaults and relation are written once.
LinkSettings = declared(
    type(
        "LinkSettings",
        (),
        {
            "__doc__": "The parameters of :class:`LinkParameters` as a frozen value; :func:`open_link` takes it.",
            "__module__": __name__,
            "__annotations__": {f.name: f.type for f in fields(LinkParameters)},
            **{f.name: f.default for f in fields(LinkParameters)},
            "check_relations": LinkParameters.check_relations,
        },
    ),
    value=True,
)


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
        except PORT_ERRORS as exc:
            self._port = None
            raise DeviceDisconnected(f"cannot open {self.url}: {exc}") from exc
        self._pending.clear()

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except PORT_ERRORS:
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

    def drain(self) -> None:
        """Let the rest of a damaged or late reply arrive, then drop it, so it cannot pose as the next one."""
        time.sleep(min(SETTLE_S, self.timeout_s))
        self.discard_input()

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
        except PORT_ERRORS as exc:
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
            except PORT_ERRORS as exc:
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
        except PORT_ERRORS as exc:
            raise DeviceDisconnected(f"{self.url}: {exc}") from exc


def open_link(settings: LinkSettings, baudrate: int = 115200) -> SerialLink:
    """Open the reconnecting link to ``settings.url`` with the settings' timeout and backoff."""
    if not settings.url:
        raise ValueError("device.url is empty: give a serial port, a socket:// URL or an emulator's pty")
    link = SerialLink(
        settings.url,
        baudrate=baudrate,
        timeout_s=settings.timeout_s,
        reconnect_attempts=settings.reconnect_attempts,
        backoff_initial_s=settings.backoff_initial_s,
        backoff_max_s=settings.backoff_max_s,
    )
    link.open()
    return link


def with_retries(
    link: SerialLink,
    exchange: Callable[[], T],
    what: str,
    retries: int,
    *,
    reconnect: bool = True,
    restore: Callable[[], None] | None = None,
    retryable: Callable[[DeviceError], bool] = lambda exc: False,
    on_retry: Callable[[DeviceError], None] | None = None,
) -> T:
    """The result of ``exchange`` (send a command, read its reply), repeated the one way every driver repeats it.

    * A damaged or missing reply (:class:`ProtocolError`, :class:`DeviceTimeout`, or a device error
      that ``retryable`` accepts, such as the device's own "your command arrived damaged") is drained
      (:meth:`SerialLink.drain`) and the exchange run again, up to ``retries`` times; then
      :class:`DeviceTimeout` names ``what`` and the last failure.
    * A lost port (:class:`DeviceDisconnected`), where ``reconnect`` allows it, is reopened once per
      call (:meth:`SerialLink.reconnect`: ``reconnect_attempts`` tries with the settings' exponential
      backoff), ``restore`` brings the device back into the driver's state, and the exchange is run
      again without using up a retry; a second loss in the same call is raised, and so is the first
      one where ``reconnect`` is false (a multi-step setup must not rerun itself from within).

    ``on_retry`` is called before each rerun after a damaged reply (count it, restart a stream).
    Errors from ``restore`` and every other :class:`DeviceError` are raised as they are.
    """
    reconnected = False
    attempt = 0
    while True:
        # The outer handler also catches a port lost while a damaged reply is drained or a rerun prepared.
        try:
            try:
                return exchange()
            except DeviceError as exc:
                if not (isinstance(exc, ProtocolError | DeviceTimeout) or retryable(exc)):
                    raise
                link.drain()
                if attempt == retries:
                    raise DeviceTimeout(f"{what}: no valid reply after {retries + 1} tries ({exc})") from exc
                attempt += 1
                log.debug("%s: %s; retrying", what, exc)
                if on_retry is not None:
                    on_retry(exc)
        except DeviceDisconnected as exc:
            if not reconnect or reconnected:
                raise
            reconnected = True
            log.warning("%s: %s; reconnecting", what, exc)
            link.reconnect()
            if restore is not None:
                restore()
