"""NDI Polaris optical tracker: the serial API subset a tracking application needs (seed §4.4.7).

Wire format (NDI combined API, the part implemented here):

* Commands are ASCII, ended by CR. ``CMD:params`` is followed by the 4-hex-digit CRC-16/ARC of
  ``CMD:params``; the space form ``CMD params`` carries no CRC (the emulator accepts both, the driver
  always sends the CRC form).
* Text replies are ``<text><CRC16 as 4 hex><CR>``: ``OKAY``, ``ERRORxx`` (codes in :data:`ERRORS`),
  or command data (PHSR, TX).
* Commands: ``INIT``, ``COMM`` (baud code, data bits, parity, stop bits, handshake), ``PHSR <opt>``
  (port handles: count, then 2-hex handle + 3-hex status each), ``PINIT <h>``, ``PENA <h><prio>``,
  ``TSTART``, ``TSTOP``, ``TX 0001`` (text transforms) and ``BX 0001`` (binary transforms).
* TX reply, per handle: handle, then ``MISSING`` + port status (8 hex) + frame (8 hex), ``DISABLED``,
  or the quaternion q0 qx qy qz (sign + 5 digits, ×10⁻⁴), position x y z (sign + 6 digits, ×10⁻² mm),
  RMS error (sign + 5 digits, ×10⁻⁴ mm), port status, frame number; each handle ends with LF; then the
  system status (4 hex).
* BX reply: ``C4 A5`` start, uint16 body length, uint16 header CRC; body = handle count, then per
  handle: handle, status (1 valid, 2 missing, 4 disabled), 8 float32 (quaternion, position mm, error
  mm) if valid, uint32 port status and uint32 frame number unless disabled; then uint16 system status;
  then the uint16 body CRC. Little-endian throughout.

Frames advance at the tracker's 60 Hz; a tool the cameras cannot see is reported MISSING (not frozen).
The emulator also takes ``SIMPOSE <h> x y z q0 qx qy qz`` (not an NDI command): the physical world
moving tool ``h``, used by simulations (pivoting, touching fiducials).
``scikit-surgerynditracker``/``ndicapy`` are not installable here (ndicapy has no wheel in our package
index), so the protocol peer in the tests is this module's own codec, checked against the NDI
documentation's field layout and the CRC-16/ARC check value.
"""

from __future__ import annotations

import logging
import struct
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sensorbot.devices.checksums import crc16_arc
from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.link import DeviceDisconnected, DeviceError, DeviceTimeout, ProtocolError, SerialLink, open_link
from sensorbot.registry import DEVICE

log = logging.getLogger(__name__)


ERRORS: dict[int, str] = {
    0x01: "invalid command",
    0x02: "command too long",
    0x03: "command too short",
    0x04: "invalid CRC calculated for command",
    0x05: "time-out on command execution",
    0x06: "unable to set up new communication parameters",
    0x07: "incorrect number of command parameters",
    0x08: "invalid port handle selected",
    0x09: "invalid tracking priority",
    0x0C: "command invalid in the current operating mode",
}

BAUD_CODES: dict[int, int] = {0: 9600, 1: 14400, 2: 19200, 3: 38400, 4: 57600, 5: 115200, 6: 921600, 7: 1228739}

PORT_OCCUPIED = 0x01
PORT_INITIALIZED = 0x10
PORT_ENABLED = 0x20

BX_START = b"\xc4\xa5"
STATUS_VALID, STATUS_MISSING, STATUS_DISABLED = 0x01, 0x02, 0x04
_STATUS_NAMES = {STATUS_VALID: "valid", STATUS_MISSING: "missing", STATUS_DISABLED: "disabled"}


class NdiError(DeviceError):
    """The tracker answered ``ERRORxx``."""

    def __init__(self, code: int) -> None:
        self.code = code
        super().__init__(f"NDI error {code:02X}: {ERRORS.get(code, 'unknown error')}")


@dataclass(frozen=True)
class ToolFrame:
    """One tool in one tracker frame; ``quaternion`` is (q0, qx, qy, qz), positions in mm."""

    handle: int
    status: Literal["valid", "missing", "disabled"]
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    position_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    error_mm: float = 0.0
    port_status: int = 0
    frame: int = 0

    def matrix(self) -> np.ndarray:
        """The 4×4 homogeneous tracker-from-tool transform (mm); NaN when the tool is not visible."""
        from scipy.spatial.transform import Rotation

        out = np.full((4, 4), np.nan)
        if self.status != "valid":
            return out
        q0, qx, qy, qz = self.quaternion
        out[:3, :3] = Rotation.from_quat([qx, qy, qz, q0]).as_matrix()
        out[:3, 3] = self.position_mm
        out[3] = (0, 0, 0, 1)
        return out


@dataclass(frozen=True)
class TrackerFrame:
    """All tools of one reply; ``host_time_s`` is the host's monotonic clock when the reply arrived."""

    tools: dict[int, ToolFrame]
    system_status: int
    host_time_s: float
    frame_rate_hz: float = 60.0

    @property
    def frame(self) -> int:
        return max((t.frame for t in self.tools.values()), default=0)

    @property
    def device_time_s(self) -> float:
        """The tracker's own time of this frame: frame number over the frame rate (since TSTART)."""
        return self.frame / self.frame_rate_hz


# ---------------------------------------------------------------------------------------------- codec


def encode_command(command: str, params: str = "") -> bytes:
    """``CMD:params`` + CRC + CR, the checksummed command form."""
    body = f"{command}:{params}"
    return f"{body}{crc16_arc(body.encode('ascii')):04X}\r".encode("ascii")


def decode_command(line: bytes) -> tuple[str, str]:
    """(command, params) from one CR-terminated command; :class:`NdiError` 04 on a bad CRC."""
    text = line.rstrip(b"\r").decode("ascii", errors="replace")
    if ":" in text:
        body, crc_text = text[:-4], text[-4:]
        try:
            crc = int(crc_text, 16)
        except ValueError:
            raise NdiError(0x04) from None
        if crc != crc16_arc(body.encode("ascii", errors="replace")):
            raise NdiError(0x04)
        command, _, params = body.partition(":")
    else:
        command, _, params = text.partition(" ")
    if not command:
        raise NdiError(0x03)
    return command.upper(), params


def encode_reply(text: str) -> bytes:
    return f"{text}{crc16_arc(text.encode('ascii')):04X}\r".encode("ascii")


def decode_reply(line: bytes) -> str:
    """The text of a CR-terminated reply; :class:`ProtocolError` on a bad CRC, :class:`NdiError` on ERROR."""
    if len(line) < 5 or not line.endswith(b"\r"):
        raise ProtocolError(f"truncated NDI reply {line!r}")
    text = line[:-5].decode("ascii", errors="replace")
    try:
        crc = int(line[-5:-1], 16)
    except ValueError:
        raise ProtocolError(f"NDI reply {line!r} does not end in a hex CRC") from None
    if crc != crc16_arc(line[:-5]):
        raise ProtocolError(f"bad CRC in NDI reply {line!r}")
    if text.startswith("ERROR"):
        try:
            code = int(text[5:7], 16)
        except ValueError:
            raise ProtocolError(f"malformed NDI error reply {text!r}") from None
        raise NdiError(code)
    return text


def _signed(value: float, digits: int, scale: float) -> str:
    limit = 10**digits - 1
    count = int(round(value * scale))
    count = max(-limit, min(limit, count))
    return f"{'-' if count < 0 else '+'}{abs(count):0{digits}d}"


def encode_tx(tools: Sequence[ToolFrame], system_status: int = 0) -> str:
    """The text of a ``TX 0001`` reply (before CRC)."""
    parts = [f"{len(tools):02X}"]
    for tool in tools:
        parts.append(f"{tool.handle:02X}")
        if tool.status == "disabled":
            parts.append("DISABLED\n")
            continue
        if tool.status == "missing":
            parts.append(f"MISSING{tool.port_status:08X}{tool.frame:08X}\n")
            continue
        parts.append("".join(_signed(q, 5, 1e4) for q in tool.quaternion))
        parts.append("".join(_signed(p, 6, 1e2) for p in tool.position_mm))
        parts.append(_signed(tool.error_mm, 5, 1e4))
        parts.append(f"{tool.port_status:08X}{tool.frame:08X}\n")
    parts.append(f"{system_status:04X}")
    return "".join(parts)


def decode_tx(text: str) -> tuple[list[ToolFrame], int]:
    """Tools and system status from the text of a ``TX 0001`` reply."""
    try:
        count = int(text[:2], 16)
        pos = 2
        tools = []
        for _ in range(count):
            handle = int(text[pos : pos + 2], 16)
            pos += 2
            if text.startswith("DISABLED", pos):
                tools.append(ToolFrame(handle, "disabled"))
                pos += len("DISABLED\n")
                continue
            if text.startswith("MISSING", pos):
                pos += len("MISSING")
                port, frame = int(text[pos : pos + 8], 16), int(text[pos + 8 : pos + 16], 16)
                tools.append(ToolFrame(handle, "missing", port_status=port, frame=frame))
                pos += 17
                continue
            quat = tuple(int(text[pos + 6 * i : pos + 6 * i + 6]) / 1e4 for i in range(4))
            pos += 24
            position = tuple(int(text[pos + 7 * i : pos + 7 * i + 7]) / 1e2 for i in range(3))
            pos += 21
            error = int(text[pos : pos + 6]) / 1e4
            pos += 6
            port, frame = int(text[pos : pos + 8], 16), int(text[pos + 8 : pos + 16], 16)
            pos += 16
            if text[pos] != "\n":
                raise ValueError("handle record not ended by LF")
            pos += 1
            tools.append(ToolFrame(handle, "valid", quat, position, error, port, frame))  # type: ignore[arg-type]
        system_status = int(text[pos : pos + 4], 16)
        if pos + 4 != len(text):
            raise ValueError("trailing characters")
    except (ValueError, IndexError) as exc:
        raise ProtocolError(f"malformed TX reply {text!r}: {exc}") from None
    return tools, system_status


def encode_bx(tools: Sequence[ToolFrame], system_status: int = 0) -> bytes:
    """A complete binary ``BX 0001`` reply (header, body, CRCs)."""
    body = bytearray([len(tools)])
    for tool in tools:
        code = {"valid": STATUS_VALID, "missing": STATUS_MISSING, "disabled": STATUS_DISABLED}[tool.status]
        body += bytes([tool.handle, code])
        if tool.status == "valid":
            body += struct.pack("<8f", *tool.quaternion, *tool.position_mm, tool.error_mm)
        if tool.status != "disabled":
            body += struct.pack("<II", tool.port_status, tool.frame)
    body += struct.pack("<H", system_status)
    header = BX_START + struct.pack("<H", len(body))
    return header + struct.pack("<H", crc16_arc(header)) + bytes(body) + struct.pack("<H", crc16_arc(bytes(body)))


def decode_bx_header(header: bytes) -> int:
    """Body length from the 6-byte BX header; :class:`ProtocolError` if it is not a valid header."""
    if len(header) != 6 or header[:2] != BX_START:
        raise ProtocolError(f"not a BX header: {header!r}")
    (crc,) = struct.unpack("<H", header[4:6])
    if crc != crc16_arc(header[:4]):
        raise ProtocolError("bad BX header CRC")
    return struct.unpack("<H", header[2:4])[0]


def decode_bx_body(body_and_crc: bytes) -> tuple[list[ToolFrame], int]:
    """Tools and system status from a BX body followed by its 2-byte CRC."""
    body, (crc,) = body_and_crc[:-2], struct.unpack("<H", body_and_crc[-2:])
    if crc != crc16_arc(body):
        raise ProtocolError("bad BX body CRC")
    try:
        count, pos, tools = body[0], 1, []
        for _ in range(count):
            handle, code = body[pos], body[pos + 1]
            pos += 2
            status = _STATUS_NAMES[code]
            if status == "valid":
                values = struct.unpack_from("<8f", body, pos)
                pos += 32
                port, frame = struct.unpack_from("<II", body, pos)
                pos += 8
                tools.append(
                    ToolFrame(handle, "valid", tuple(values[:4]), tuple(values[4:7]), values[7], port, frame)  # type: ignore[arg-type]
                )
            elif status == "missing":
                port, frame = struct.unpack_from("<II", body, pos)
                pos += 8
                tools.append(ToolFrame(handle, "missing", port_status=port, frame=frame))
            else:
                tools.append(ToolFrame(handle, "disabled"))
        (system_status,) = struct.unpack_from("<H", body, pos)
        if pos + 2 != len(body):
            raise ValueError("trailing bytes")
    except (KeyError, IndexError, struct.error, ValueError) as exc:
        raise ProtocolError(f"malformed BX body: {exc}") from None
    return tools, system_status


# ------------------------------------------------------------------------------------------- emulator


@dataclass
class EmulatedTool:
    """A tool the emulated cameras see: a pose (mm, unit quaternion q0 qx qy qz), optional circular
    motion in the tracker's x-y plane, and time intervals (s since the emulator started) when it is MISSING."""

    handle: int
    position_mm: Sequence[float] = (0.0, 0.0, -1500.0)
    quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    motion_radius_mm: float = 0.0
    motion_hz: float = 0.0
    missing_s: Sequence[Sequence[float]] = field(default_factory=list)
    error_mm: float = 0.12
    initialized: bool = False
    enabled: bool = False

    def frame(self, t: float, frame: int) -> ToolFrame:
        port = PORT_OCCUPIED | (PORT_INITIALIZED if self.initialized else 0) | (PORT_ENABLED if self.enabled else 0)
        if not self.enabled:
            return ToolFrame(self.handle, "disabled")
        if any(lo <= t < hi for lo, hi in self.missing_s):
            return ToolFrame(self.handle, "missing", port_status=port, frame=frame)
        phase = 2 * np.pi * self.motion_hz * t
        x, y, z = self.position_mm
        position = (
            x + self.motion_radius_mm * np.cos(phase),
            y + self.motion_radius_mm * np.sin(phase),
            z,
        )
        q = np.asarray(self.quaternion, dtype=float)
        q = q / np.linalg.norm(q)
        return ToolFrame(self.handle, "valid", tuple(q), position, self.error_mm, port, frame)  # type: ignore[arg-type]


@emulator("polaris")
class PolarisEmulator(EmulatedDevice):
    """State machine of a Polaris: setup mode → (PINIT, PENA) → TSTART tracking at ``frame_rate_hz``."""

    def __init__(self, tools: Sequence[Mapping[str, Any]] = ({"handle": 1},), frame_rate_hz: float = 60.0) -> None:
        self.tools = {int(t["handle"]): EmulatedTool(**t) for t in tools}
        self.frame_rate_hz = frame_rate_hz
        self.start = time.monotonic()
        self.tracking_since: float | None = None
        self.initialized = False
        self._buffer = bytearray()

    def feed(self, data: bytes, now: float) -> list[bytes]:
        self._buffer += data
        replies = []
        while (end := self._buffer.find(b"\r")) >= 0:
            line = bytes(self._buffer[: end + 1])
            del self._buffer[: end + 1]
            try:
                replies.append(self._handle(*decode_command(line), now))
            except NdiError as exc:
                replies.append(encode_reply(f"ERROR{exc.code:02X}"))
        return replies

    def _frames(self, now: float) -> list[ToolFrame]:
        assert self.tracking_since is not None
        frame = int((now - self.tracking_since) * self.frame_rate_hz) + 1
        return [tool.frame(now - self.start, frame) for tool in self.tools.values()]

    def _handle(self, command: str, params: str, now: float) -> bytes:
        tracking = self.tracking_since is not None
        if command == "INIT":
            self.initialized, self.tracking_since = True, None
            for tool in self.tools.values():
                tool.initialized = tool.enabled = False
            return encode_reply("OKAY")
        if command == "COMM":
            if len(params) != 5 or not params.isdigit() or int(params[0]) not in BAUD_CODES:
                raise NdiError(0x06)
            return encode_reply("OKAY")
        if not self.initialized:
            raise NdiError(0x0C)
        if command == "PHSR":
            option = int(params or "0", 16)
            wanted = {
                0: lambda t: True,
                1: lambda t: False,
                2: lambda t: not t.initialized,
                3: lambda t: t.initialized and not t.enabled,
                4: lambda t: t.enabled,
            }.get(option)
            if wanted is None:
                raise NdiError(0x07)
            chosen = [t for t in self.tools.values() if wanted(t)]
            status = lambda t: PORT_OCCUPIED | (PORT_INITIALIZED * t.initialized) | (PORT_ENABLED * t.enabled)  # noqa: E731
            return encode_reply(f"{len(chosen):02X}" + "".join(f"{t.handle:02X}{status(t):03X}" for t in chosen))
        if command in ("PINIT", "PENA"):
            if tracking:
                raise NdiError(0x0C)
            try:
                tool = self.tools[int(params[:2], 16)]
            except (ValueError, KeyError):
                raise NdiError(0x08) from None
            if command == "PINIT":
                tool.initialized = True
            else:
                if params[2:3] not in ("S", "D", "B"):
                    raise NdiError(0x09)
                if not tool.initialized:
                    raise NdiError(0x0C)
                tool.enabled = True
            return encode_reply("OKAY")
        if command == "TSTART":
            self.tracking_since = now
            return encode_reply("OKAY")
        if command == "TSTOP":
            self.tracking_since = None
            return encode_reply("OKAY")
        if command == "SIMPOSE":
            # Emulator only (not NDI): the world moves tool HH to x y z (mm), q0 qx qy qz.
            try:
                handle, *values = params.split()
                tool = self.tools[int(handle, 16)]
                x, y, z, *q = (float(v) for v in values)
            except (ValueError, KeyError):
                raise NdiError(0x07) from None
            if len(q) != 4:
                raise NdiError(0x07)
            tool.position_mm, tool.quaternion, tool.motion_radius_mm = (x, y, z), tuple(q), 0.0
            return encode_reply("OKAY")
        if command in ("TX", "BX"):
            if not tracking:
                raise NdiError(0x0C)
            frames = self._frames(now)
            return encode_reply(encode_tx(frames)) if command == "TX" else encode_bx(frames)
        raise NdiError(0x01)

    def break_checksum(self, message: bytes) -> bytes:
        damaged = bytearray(message)
        if message.startswith(BX_START):
            damaged[-1] ^= 0x5A
        else:
            # Replace the first CRC hex digit by a different hex digit: framing stays valid.
            damaged[-5] = ord("0") if damaged[-5] != ord("0") else ord("1")
        return bytes(damaged)

    def on_disconnect(self) -> None:
        self._buffer.clear()


# --------------------------------------------------------------------------------------------- driver


@DEVICE.register("polaris")
class PolarisTracker:
    """Driver of an NDI Polaris (or its emulator) over any pyserial URL.

    ``connect()`` runs INIT, COMM (switch to ``tracking_baudrate``), PHSR/PINIT/PENA for every tool
    and TSTART; ``read_frame()`` sends BX (or TX) and returns a :class:`TrackerFrame`. Replies with
    a bad checksum, truncated or missing replies are retried up to ``retries`` times; a lost port is
    reopened with exponential backoff and the setup sequence rerun. ``stale_after_s`` is when a tool
    not seen valid is reported stale by :meth:`is_stale`; ``frame_rate_hz`` turns frame numbers into
    the tracker's own timestamps (``TrackerFrame.device_time_s``).
    """

    def __init__(
        self,
        url: str = "",
        baudrate: int = 9600,
        tracking_baudrate: int = 115200,
        timeout_s: float = 0.5,
        reply_format: Literal["bx", "tx"] = "bx",
        retries: int = 3,
        reconnect_attempts: int = 8,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
        stale_after_s: float = 0.5,
        frame_rate_hz: float = 60.0,
    ) -> None:
        if tracking_baudrate not in BAUD_CODES.values():
            raise ValueError(f"tracking_baudrate {tracking_baudrate} is not an NDI rate: {sorted(BAUD_CODES.values())}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.url = url
        self.baudrate = baudrate
        self.tracking_baudrate = tracking_baudrate
        self.timeout_s = timeout_s
        self.reply_format = reply_format
        self.retries = retries
        self.reconnect_attempts = reconnect_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.stale_after_s = stale_after_s
        self.frame_rate_hz = frame_rate_hz
        self.link: SerialLink | None = None
        self.handles: list[int] = []
        self.last_valid_s: dict[int, float] = {}
        self.retried = 0

    def connect(self) -> None:
        self.link = open_link(self)
        self._setup()

    def _setup(self) -> None:
        assert self.link is not None
        self.link.set_baudrate(self.baudrate)
        self.command("INIT")
        code = {v: k for k, v in BAUD_CODES.items()}[self.tracking_baudrate]
        self.command("COMM", f"{code}0000")
        self.link.set_baudrate(self.tracking_baudrate)
        for handle in self._port_handles("01") + self._port_handles("02"):
            self.command("PINIT", f"{handle:02X}")
        for handle in self._port_handles("03"):
            self.command("PENA", f"{handle:02X}D")
        self.handles = self._port_handles("04")
        self.command("TSTART")

    def _port_handles(self, option: str) -> list[int]:
        text = self.command("PHSR", option)
        count = int(text[:2], 16)
        return [int(text[2 + 5 * i : 4 + 5 * i], 16) for i in range(count)]

    def command(self, command: str, params: str = "") -> str:
        """Send one text command and return its reply text, retrying on damaged or missing replies."""
        return self._transact(command, params, binary=False)  # type: ignore[return-value]

    def _transact(self, command: str, params: str, binary: bool) -> str | tuple[list[ToolFrame], int]:
        assert self.link is not None, "call connect() first"
        last: DeviceError | None = None
        for _ in range(self.retries + 1):
            self.link.write(encode_command(command, params))
            try:
                return self._read_binary() if binary else decode_reply(self.link.read_until(b"\r"))
            except (ProtocolError, DeviceTimeout) as exc:
                last = exc
                self.retried += 1
                log.debug("%s %s: %s; retrying", command, params, exc)
                # Let the rest of a damaged reply arrive before dropping it, so it cannot pose as the next one.
                time.sleep(min(0.02, self.timeout_s))
                self.link.discard_input()
            except NdiError as exc:
                if exc.code != 0x04:
                    raise
                last = exc
                self.retried += 1
        raise DeviceTimeout(f"{command} {params}: no valid reply after {self.retries + 1} tries ({last})")

    def _read_binary(self) -> tuple[list[ToolFrame], int]:
        assert self.link is not None
        header = self.link.read_exact(6)
        if header[:2] != BX_START:
            if header.startswith(b"ERROR"):
                decode_reply(header + self.link.read_until(b"\r"))
            raise ProtocolError(f"expected a BX reply, got {header!r}")
        length = decode_bx_header(header)
        return decode_bx_body(self.link.read_exact(length + 2))

    def read_frame(self) -> TrackerFrame:
        """The tracker's current frame; reconnects and re-runs the setup if the port went away."""
        for attempt in range(2):
            try:
                if self.reply_format == "bx":
                    tools, status = self._transact("BX", "0001", binary=True)  # type: ignore[misc]
                else:
                    tools, status = decode_tx(self.command("TX", "0001"))
                break
            except DeviceDisconnected:
                if attempt:
                    raise
                self._recover()
        now = time.monotonic()
        for tool in tools:
            if tool.status == "valid":
                self.last_valid_s[tool.handle] = now
        return TrackerFrame({t.handle: t for t in tools}, status, now, self.frame_rate_hz)

    def _recover(self) -> None:
        assert self.link is not None
        log.warning("%s disconnected; reconnecting", self.url)
        self.link.reconnect()
        self._setup()

    def is_stale(self, handle: int, now: float | None = None) -> bool:
        """True if ``handle`` has not been seen valid within ``stale_after_s`` seconds."""
        seen = self.last_valid_s.get(handle)
        now = time.monotonic() if now is None else now
        return seen is None or now - seen > self.stale_after_s

    def close(self) -> None:
        if self.link is not None:
            try:
                if self.link.is_open:
                    self.command("TSTOP")
            except DeviceError:
                log.debug("TSTOP on close failed; closing anyway")
            self.link.close()
            self.link = None
