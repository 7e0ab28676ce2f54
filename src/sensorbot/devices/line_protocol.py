"""The checked ASCII line protocol of the devices whose real protocol is not public (VERAX, AESOP).

Neither the VERAX spectrometer's nor the AESOP 1000 controller's wire protocol is published (the seed's
AESOP ran a custom control system, §4.4.2), so their drivers speak this small stand-in, behind a
driver interface that a real protocol can replace:

* Text line: ``<text>*<CRC-16/ARC of text as 4 hex digits><CR>``. Replies start with ``OK`` (then
  values) or ``ERR <code> <message>``.
* Binary array (spectra, wavelengths): ``#``, uint32 count, uint8 flags, ``count`` float32, uint16
  CRC-16/ARC of everything after ``#``. Little-endian.
"""

from __future__ import annotations

import struct

import numpy as np

from sensorbot.devices.checksums import crc16_arc
from sensorbot.devices.link import DeviceError, ProtocolError, SerialLink

ARRAY_START = b"#"
_ARRAY_HEADER = struct.Struct("<IB")


class DeviceRefused(DeviceError):
    """The device understood the command and refused it (``ERR <code> <message>``)."""

    def __init__(self, code: int, message: str) -> None:
        self.code = code
        super().__init__(f"error {code}: {message}")


def encode_line(text: str) -> bytes:
    raw = text.encode("ascii")
    return raw + f"*{crc16_arc(raw):04X}\r".encode("ascii")


def decode_line(line: bytes) -> str:
    """The text of a checked line; :class:`ProtocolError` if truncated or the CRC is wrong."""
    if len(line) < 6 or not line.endswith(b"\r") or line[-6:-5] != b"*":
        raise ProtocolError(f"malformed line {line!r}")
    raw = line[:-6]
    try:
        crc = int(line[-5:-1], 16)
    except ValueError:
        raise ProtocolError(f"line {line!r} does not end in a hex CRC") from None
    if crc != crc16_arc(raw):
        raise ProtocolError(f"bad CRC in line {line!r}")
    return raw.decode("ascii", errors="replace")


def decode_reply(line: bytes) -> str:
    """The values after ``OK`` of a reply line; :class:`DeviceRefused` for ``ERR``."""
    text = decode_line(line)
    if text.startswith("ERR"):
        _, code, *message = text.split(" ", 2)
        raise DeviceRefused(int(code), message[0] if message else "")
    if not text.startswith("OK"):
        raise ProtocolError(f"unexpected reply {text!r}")
    return text[2:].strip()


def encode_array(values: np.ndarray, flags: int = 0) -> bytes:
    body = _ARRAY_HEADER.pack(len(values), flags) + np.asarray(values, dtype="<f4").tobytes()
    return ARRAY_START + body + struct.pack("<H", crc16_arc(body))


def read_array(link: SerialLink) -> tuple[np.ndarray, int]:
    """Read a binary array reply (or raise the device's ``ERR`` line) from ``link``."""
    first = link.read_exact(1)
    if first != ARRAY_START:
        decode_reply(first + link.read_until(b"\r"))
        raise ProtocolError(f"expected a binary array, got a text reply starting {first!r}")
    header = link.read_exact(_ARRAY_HEADER.size)
    count, flags = _ARRAY_HEADER.unpack(header)
    if count > 1 << 20:
        raise ProtocolError(f"implausible array length {count}")
    rest = link.read_exact(4 * count + 2)
    body = header + rest[:-2]
    if struct.unpack("<H", rest[-2:])[0] != crc16_arc(body):
        raise ProtocolError("bad CRC in binary array")
    return np.frombuffer(rest[:-2], dtype="<f4").astype(float), flags


def break_checksum(message: bytes) -> bytes:
    """``message`` with its CRC altered (framing intact), for fault injection."""
    damaged = bytearray(message)
    if message.startswith(ARRAY_START):
        damaged[-1] ^= 0x5A
    else:
        damaged[-5] = ord("0") if damaged[-5] != ord("0") else ord("1")
    return bytes(damaged)
