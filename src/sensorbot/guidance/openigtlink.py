"""OpenIGTLink (version 1 header) streaming to 3D Slicer: TRANSFORM, POINT, STRING, STATUS (seed §4.4.6).

The seed's Slicer received the probe pose and coloured classification markers over TCP. This module
is the sending side: a codec (pure, bytes ↔ messages) and :class:`IgtlServer`, a multi-client
TCP server Slicer's OpenIGTLinkIF module connects to.

Wire format: a 58-byte big-endian header — uint16 version (1), char[12] type, char[20] device name,
uint64 timestamp (seconds in the upper 32 bits, fraction of 2³² in the lower), uint64 body size,
uint64 CRC-64 (ECMA-182 polynomial 0x42F0E1EBA9EA3693, no reflection, init 0) of the body — then
the body:

* TRANSFORM: 12 float32 — the rotation's three columns, then the translation (mm).
* POINT: per point 136 bytes — name char[64], group char[32], RGBA uint8[4], x y z float32,
  diameter float32, owner char[20].
* STRING: uint16 MIBenum encoding (3 US-ASCII, 106 UTF-8), uint16 length, the bytes.
* STATUS: uint16 code, int64 subcode, char[20] error name, NUL-terminated message.

Why not pyigtl's server (the tests use pyigtl as the independent *client*): it serves one client,
its handler thread busy-loops after a client disconnects, it keeps only the newest incoming message
per device name, and it never verifies the CRC of what it receives. :class:`IgtlServer` serves any
number of clients, blocks in ``select`` when idle, keeps every incoming message, drops messages whose
CRC is wrong (counted), and skips message types it does not know by their body size.

Slicer replaces a POINT node's points with each message and gives a node one colour, so markers go
out as one device per class with the class's full list resent on each change (:class:`MarkerPublisher`).
"""

from __future__ import annotations

import logging
import selectors
import socket
import struct
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import crcmod
import numpy as np

log = logging.getLogger(__name__)

crc64_ecma = crcmod.mkCrcFun(0x142F0E1EBA9EA3693, rev=False, initCrc=0, xorOut=0)
"""CRC-64/ECMA-182 as OpenIGTLink uses it (``igtl_util.c``)."""

HEADER = struct.Struct(">H12s20sQQQ")
HEADER_SIZE = HEADER.size
POINT_ELEMENT = struct.Struct(">64s32s4B3ff20s")
MAX_DEVICE_NAME = 20
KNOWN_TYPES = ("TRANSFORM", "POINT", "STRING", "STATUS")
DEFAULT_MAX_BODY_BYTES = 1 << 20  # 1 MiB: a POINT list of ~7700 markers; nothing sensorbot receives is larger


class BodyTooLarge(ValueError):
    """A message header declares a body larger than the reader accepts."""


@dataclass(frozen=True)
class IgtlMessage:
    """A decoded message: ``type``, ``device_name``, ``timestamp_s`` and the raw ``body``."""

    type: str
    device_name: str
    timestamp_s: float
    body: bytes
    version: int = 1


@dataclass(frozen=True)
class PointItem:
    """One marker of a POINT message: position in mm, RGBA 0–255, diameter in mm."""

    name: str
    position_mm: tuple[float, float, float]
    rgba: tuple[int, int, int, int] = (255, 0, 0, 255)
    diameter_mm: float = 3.0
    group: str = "Fiducial"
    owner: str = ""


def _fixed(text: str, size: int, what: str) -> bytes:
    raw = text.encode("ascii")
    if len(raw) > size:
        raise ValueError(f"{what} {text!r} is longer than {size} bytes")
    return raw


def _text(raw: bytes) -> str:
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


def encode_timestamp(seconds: float) -> int:
    whole = int(seconds)
    return (whole << 32) | int((seconds - whole) * 2**32)


def decode_timestamp(value: int) -> float:
    return (value >> 32) + (value & 0xFFFFFFFF) / 2**32


def pack_message(kind: str, device_name: str, body: bytes, timestamp_s: float | None = None) -> bytes:
    """Header + body with the body's CRC-64. ``timestamp_s`` defaults to now (Unix time)."""
    stamp = time.time() if timestamp_s is None else timestamp_s
    header = HEADER.pack(
        1,
        _fixed(kind, 12, "message type"),
        _fixed(device_name, MAX_DEVICE_NAME, "device name"),
        encode_timestamp(stamp),
        len(body),
        crc64_ecma(body),
    )
    return header + body


def transform_body(matrix: np.ndarray) -> bytes:
    matrix = np.asarray(matrix, dtype=float)
    if matrix.shape != (4, 4):
        raise ValueError(f"a TRANSFORM needs a 4×4 matrix, got shape {matrix.shape}")
    values = np.concatenate([matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3]])
    return values.astype(">f4").tobytes()


def pack_transform(device_name: str, matrix: np.ndarray, timestamp_s: float | None = None) -> bytes:
    return pack_message("TRANSFORM", device_name, transform_body(matrix), timestamp_s)


def point_body(points: Sequence[PointItem]) -> bytes:
    return b"".join(
        POINT_ELEMENT.pack(
            _fixed(p.name, 64, "point name"),
            _fixed(p.group, 32, "point group"),
            *(int(c) for c in p.rgba),
            *(float(x) for x in p.position_mm),
            float(p.diameter_mm),
            _fixed(p.owner, 20, "point owner"),
        )
        for p in points
    )


def pack_points(device_name: str, points: Sequence[PointItem], timestamp_s: float | None = None) -> bytes:
    return pack_message("POINT", device_name, point_body(points), timestamp_s)


def pack_string(device_name: str, text: str, timestamp_s: float | None = None) -> bytes:
    raw = text.encode("utf-8")
    encoding = 3 if raw.isascii() else 106
    return pack_message("STRING", device_name, struct.pack(">HH", encoding, len(raw)) + raw, timestamp_s)


STATUS_OK, STATUS_NOT_READY, STATUS_DISABLED = 1, 6, 13


def pack_status(
    device_name: str, code: int, message: str, subcode: int = 0, error_name: str = "", timestamp_s: float | None = None
) -> bytes:
    body = struct.pack(">Hq20s", code, subcode, _fixed(error_name, 20, "error name")) + message.encode() + b"\x00"
    return pack_message("STATUS", device_name, body, timestamp_s)


def decode_status(body: bytes) -> tuple[int, int, str, str]:
    code, subcode, name = struct.unpack_from(">Hq20s", body)
    return code, subcode, _text(name), body[30:].split(b"\x00", 1)[0].decode()


class MessageReader:
    """Splits a byte stream into messages; drops (and counts) messages with a wrong CRC.

    Unknown types are returned like known ones (their body is skipped by size, never parsed), so a
    caller can ignore them; ``crc_errors`` counts dropped messages. A header declaring a body over
    ``max_body_bytes`` raises :class:`BodyTooLarge` before anything of that body is buffered.
    """

    def __init__(self, check_crc: bool = True, max_body_bytes: int = DEFAULT_MAX_BODY_BYTES) -> None:
        self.check_crc = check_crc
        self.max_body_bytes = max_body_bytes
        self.crc_errors = 0
        self._buffer = bytearray()

    def feed(self, data: bytes) -> Iterator[IgtlMessage]:
        self._buffer += data
        while len(self._buffer) >= HEADER_SIZE:
            version, kind, name, stamp, size, crc = HEADER.unpack_from(self._buffer)
            if size > self.max_body_bytes:
                self._buffer.clear()
                raise BodyTooLarge(
                    f"{_text(kind)} message {_text(name)!r} declares a {size}-byte body; the limit is "
                    f"{self.max_body_bytes} bytes"
                )
            if len(self._buffer) < HEADER_SIZE + size:
                return
            body = bytes(self._buffer[HEADER_SIZE : HEADER_SIZE + size])
            del self._buffer[: HEADER_SIZE + size]
            if self.check_crc and crc64_ecma(body) != crc:
                self.crc_errors += 1
                log.warning("dropped %s message %r with a bad CRC-64", _text(kind), _text(name))
                continue
            yield IgtlMessage(_text(kind), _text(name), decode_timestamp(stamp), body, version)


@dataclass
class _Client:
    sock: socket.socket
    address: tuple[str, int]
    reader: MessageReader = field(default_factory=MessageReader)
    lock: threading.Lock = field(default_factory=threading.Lock)


class IgtlServer:
    """A TCP OpenIGTLink server: broadcast messages to every connected client; keep what they send.

    ``port=0`` picks a free port (see ``.port`` after :meth:`start`). ``received`` holds every valid
    incoming message of a known type in arrival order (clear it as you go); other types are skipped by
    their body size and counted in ``skipped_unknown``, bad CRCs in ``crc_errors``. A client whose
    message header declares a body over ``max_body_bytes`` is disconnected and counted in
    ``oversized_dropped`` (the server never buffers what a client merely claims it will send).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 18944,
        send_timeout_s: float = 1.0,
        max_body_bytes: int = DEFAULT_MAX_BODY_BYTES,
    ) -> None:
        if not 0 <= int(port) <= 65535:
            raise ValueError(f"OpenIGTLink port {port} is outside 0..65535")
        self.host = host
        self.port = port
        self.send_timeout_s = send_timeout_s
        self.max_body_bytes = int(max_body_bytes)
        self.oversized_dropped = 0
        self.received: list[IgtlMessage] = []
        self.crc_errors = 0
        self.skipped_unknown = 0
        self.sent_messages = 0
        self._clients: dict[int, _Client] = {}
        self._clients_lock = threading.Lock()
        self._listener: socket.socket | None = None
        self._selector: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()

    @property
    def n_clients(self) -> int:
        with self._clients_lock:
            return len(self._clients)

    def start(self) -> IgtlServer:
        self._listener = socket.create_server((self.host, self.port), reuse_port=False)
        self._listener.setblocking(False)
        self.port = self._listener.getsockname()[1]
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._listener, selectors.EVENT_READ, "accept")
        self._selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._thread = threading.Thread(target=self._serve, name="igtl-server", daemon=True)
        self._thread.start()
        return self

    def _serve(self) -> None:
        assert self._selector is not None and self._listener is not None
        while not self._stop.is_set():
            for key, _ in self._selector.select(timeout=0.5):
                if key.data == "wake":
                    self._wake_r.recv(64)
                elif key.data == "accept":
                    self._accept()
                else:
                    self._receive(key.data)

    def _accept(self) -> None:
        assert self._listener is not None and self._selector is not None
        try:
            sock, address = self._listener.accept()
        except BlockingIOError:
            return
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(self.send_timeout_s)
        client = _Client(sock, address, MessageReader(max_body_bytes=self.max_body_bytes))
        with self._clients_lock:
            self._clients[sock.fileno()] = client
        self._selector.register(sock, selectors.EVENT_READ, client)
        log.info("OpenIGTLink client %s:%d connected", *address)

    def _receive(self, client: _Client) -> None:
        try:
            data = client.sock.recv(65536)
        except (BlockingIOError, TimeoutError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(client)
            return
        before = client.reader.crc_errors
        messages: list[IgtlMessage] = []
        try:
            for message in client.reader.feed(data):
                messages.append(message)
        except BodyTooLarge as exc:
            self.oversized_dropped += 1
            log.warning("OpenIGTLink client %s:%d dropped: %s", *client.address, exc)
            self._drop(client)
        self.crc_errors += client.reader.crc_errors - before
        for message in messages:
            if message.type in KNOWN_TYPES:
                self.received.append(message)
            else:
                self.skipped_unknown += 1

    def _drop(self, client: _Client) -> None:
        with self._clients_lock:
            if self._clients.pop(client.sock.fileno(), None) is None:
                return
        try:
            if self._selector is not None:
                self._selector.unregister(client.sock)
        except (KeyError, ValueError):
            log.debug("client socket already unregistered")
        client.sock.close()
        log.info("OpenIGTLink client %s:%d disconnected", *client.address)

    def wait_for_clients(self, n: int = 1, timeout_s: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.n_clients < n:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True

    def send(self, message: bytes) -> int:
        """Send one packed message to every client; returns how many received it (slow/broken ones are dropped)."""
        with self._clients_lock:
            clients = list(self._clients.values())
        delivered = 0
        for client in clients:
            try:
                with client.lock:
                    client.sock.sendall(message)
                delivered += 1
            except OSError as exc:
                log.warning("dropping OpenIGTLink client %s:%d: %s", *client.address, exc)
                self._drop(client)
        self.sent_messages += 1
        return delivered

    def send_transform(self, device_name: str, matrix: np.ndarray, timestamp_s: float | None = None) -> int:
        return self.send(pack_transform(device_name, matrix, timestamp_s))

    def stop(self) -> None:
        self._stop.set()
        self._wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(timeout=2)
        with self._clients_lock:
            clients = list(self._clients.values())
            self._clients.clear()
        for client in clients:
            client.sock.close()
        if self._listener is not None:
            self._listener.close()
        if self._selector is not None:
            self._selector.close()
        self._wake_r.close()
        self._wake_w.close()

    def __enter__(self) -> IgtlServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def device_name_for(prefix: str, label: str) -> str:
    """A Slicer-style device name (``<prefix><Label>``) cut to OpenIGTLink's 20 bytes."""
    name = prefix + "".join(part.capitalize() for part in label.replace("-", "_").split("_"))
    return name[:MAX_DEVICE_NAME]


class MarkerPublisher:
    """Classification markers as POINT messages: one device per class, its full list resent on change.

    ``colors`` maps class labels to RGBA (0–255); unknown classes get a colour from a fixed palette.
    """

    PALETTE = ((230, 25, 75, 255), (60, 180, 75, 255), (0, 130, 200, 255), (245, 130, 48, 255), (145, 30, 180, 255))

    def __init__(
        self,
        server: IgtlServer | None,
        colors: Mapping[str, Sequence[int]] | None = None,
        prefix: str = "Markers",
        diameter_mm: float = 3.0,
    ) -> None:
        self.server = server
        self.colors = {k: tuple(int(c) for c in v) for k, v in (colors or {}).items()}
        self.prefix = prefix
        self.diameter_mm = diameter_mm
        self.markers: dict[str, list[PointItem]] = {}

    def color(self, label: str) -> tuple[int, int, int, int]:
        if label not in self.colors:
            self.colors[label] = self.PALETTE[len(self.colors) % len(self.PALETTE)]
        return self.colors[label]  # type: ignore[return-value]

    def add(self, label: str, position_mm: Sequence[float], name: str | None = None) -> bytes:
        """Add a marker of class ``label``; sends and returns the class's full POINT message."""
        items = self.markers.setdefault(label, [])
        point = PointItem(
            name or f"{label}-{len(items) + 1}",
            tuple(float(x) for x in position_mm),  # type: ignore[arg-type]
            self.color(label),
            self.diameter_mm,
            group="Marker",
            owner=label[:20],
        )
        items.append(point)
        message = pack_points(device_name_for(self.prefix, label), items)
        if self.server is not None:
            self.server.send(message)
        return message
