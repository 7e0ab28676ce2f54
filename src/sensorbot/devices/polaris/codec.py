"""NDI Polaris optical tracker: the codec of the NDI Combined API (seed §4.4.7).

Wire format (NDI Combined API over RS-232/USB):

* Commands are ASCII, ended by CR. ``CMD:params`` is followed by the 4-hex-digit CRC-16/ARC of
  ``CMD:params``; the space form ``CMD params`` carries no CRC (the emulator accepts both, the driver
  always sends the CRC form). Port handles are two hex digits, either case.
* Text replies are ``<text><CRC16 as 4 hex><CR>``: ``OKAY``, ``ERRORxx`` (codes in :data:`ERRORS`),
  or command data.
* TX reply, per handle: handle, then ``MISSING`` + port status (8 hex) + frame (8 hex), ``DISABLED``,
  or the quaternion q0 qx qy qz (sign + 5 digits, ×10⁻⁴), position x y z (sign + 6 digits, ×10⁻² mm),
  RMS error (sign + 5 digits, ×10⁻⁴ mm), port status, frame number; each handle ends with LF; then the
  system status (4 hex).
* BX reply: ``C4 A5`` start, uint16 body length, uint16 header CRC; body = handle count, then per
  handle: handle, status (1 valid, 2 missing, 4 disabled), 8 float32 (quaternion, position mm, error
  mm) if valid, uint32 port status and uint32 frame number unless disabled; then uint16 system status;
  then the uint16 body CRC. Little-endian throughout.
* Port status bits: 0x01 occupied, 0x10 initialized, 0x20 enabled, 0x40 out of volume, 0x80 partially
  out of volume.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sensorbot.devices.checksums import crc16_arc
from sensorbot.devices.link import DeviceError, ProtocolError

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
    0x0E: "selected port handle not initialized",
    0x0F: "selected port handle not enabled",
    0x23: "command parameter out of range",
    0x2B: "requested handle has not been allocated",
    0x2D: "all handles have been allocated",
    0x40: "tool definition file error (CRC failed or format invalid)",
}

BAUD_CODES: dict[int, int] = {0: 9600, 1: 14400, 2: 19200, 3: 38400, 4: 57600, 5: 115200, 6: 921600, 7: 1228739}

PORT_OCCUPIED = 0x01
PORT_INITIALIZED = 0x10
PORT_ENABLED = 0x20
PORT_OUT_OF_VOLUME = 0x40
PORT_PARTIALLY_OUT_OF_VOLUME = 0x80

REPLY_TRANSFORMS = 0x0001
REPLY_OUT_OF_VOLUME = 0x0800

BX_START = b"\xc4\xa5"
STATUS_VALID, STATUS_MISSING, STATUS_DISABLED = 0x01, 0x02, 0x04
_STATUS_NAMES = {STATUS_VALID: "valid", STATUS_MISSING: "missing", STATUS_DISABLED: "disabled"}


class NdiError(DeviceError):
    """The tracker answered ``ERRORxx``."""

    def __init__(self, code: int, context: str = "") -> None:
        self.code = code
        prefix = f"{context}: " if context else ""
        super().__init__(f"{prefix}NDI error {code:02X}: {ERRORS.get(code, 'unknown error')}")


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

    @property
    def out_of_volume(self) -> bool:
        """The tracker flagged the pose as resting on markers outside its characterized volume."""
        return bool(self.port_status & PORT_OUT_OF_VOLUME)

    @property
    def partially_out_of_volume(self) -> bool:
        return bool(self.port_status & PORT_PARTIALLY_OUT_OF_VOLUME)


@dataclass(frozen=True)
class TrackerFrame:
    """All tools of one reply; ``host_time_s`` is the host's monotonic clock when the reply arrived."""

    tools: dict[int, ToolFrame]
    system_status: int
    host_time_s: float
    frame_rate_hz: float = 60.0
    names: dict[int, str] = field(default_factory=dict)

    def tool(self, name: str) -> ToolFrame:
        """The tool loaded under ``name`` (``device.tools[].name``); KeyError naming the known tools."""
        for handle, known in self.names.items():
            if known == name and handle in self.tools:
                return self.tools[handle]
        raise KeyError(f"no tool named {name!r} in this frame; tools: {sorted(self.names.values())}")

    @property
    def frame(self) -> int:
        return max((t.frame for t in self.tools.values()), default=0)

    @property
    def device_time_s(self) -> float:
        """The tracker's own time of this frame: frame number over the frame rate (since TSTART)."""
        return self.frame / self.frame_rate_hz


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
