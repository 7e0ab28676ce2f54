"""MicroScribe-style 5-joint encoder arm (the seed's tracking arm, §4.4.1): the codec of its protocol.

The protocol below is our own description of the behaviour of the Immersion MicroScribe family as
public accounts describe it, not a transcription of Immersion's documents; where a real G2X differs,
a captured transcript should correct this module (the driver interface, :class:`MicroScribeArm`,
stays the same).

Framing: every byte that *starts* something (a command from the host, a packet or a reply from the
arm) has its top bit set; every data byte has it clear. A reader that lost its place discards bytes
until the next top-bit byte and carries on from there, so a corrupt or dropped byte costs at most one
packet.

* Sign-on: the host sends ASCII ``BEGIN``; the arm answers ``BEGIN`` (and stops streaming). Until
  then the arm ignores everything else.
* Configuration queries (one command byte each); the reply is the command byte, 7-bit data bytes and
  a 0x00 terminator: ``0xC0`` product name, ``0xC1`` model, ``0xC2`` serial number, ``0xC3``
  firmware version, ``0xC4`` comment (ASCII strings), ``0xC5`` resolution (number of joints, then the
  encoder bits of each joint).
* ``0x90`` asks for one packet, ``0x91`` starts streaming packets at the arm's rate, ``0x92`` stops.
* Packet: ``0xA0``, a button byte (bit 0 = pedal 1, bit 1 = pedal 2), a 14-bit millisecond timer
  (two 7-bit bytes, high first, wrapping every 16.384 s), then per joint a 14-bit encoder count (two
  7-bit bytes, high first; count·2π/2¹⁴ is the joint angle in [0, 2π)), then one check byte (sum of
  the data bytes modulo 128). The check byte is our addition: the arm's own packets are only
  protected by the top-bit framing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sensorbot.devices.link import ProtocolError

SIGN_ON = b"BEGIN"
QUERY_PRODUCT, QUERY_MODEL, QUERY_SERIAL, QUERY_VERSION, QUERY_COMMENT, QUERY_RESOLUTION = range(0xC0, 0xC6)
REQUEST_PACKET, START_STREAM, STOP_STREAM = 0x90, 0x91, 0x92
PACKET = 0xA0
N_JOINTS = 5
ENCODER_BITS = 14
PACKET_DATA_BYTES = 1 + 2 + 2 * N_JOINTS + 1
STRING_QUERIES: dict[int, str] = {
    QUERY_PRODUCT: "product",
    QUERY_MODEL: "model",
    QUERY_SERIAL: "serial",
    QUERY_VERSION: "version",
    QUERY_COMMENT: "comment",
}
"""The configuration queries answered with an ASCII string, and the name of each answer."""


@dataclass(frozen=True)
class ArmPacket:
    """One decoded packet: pedal bits, device timer (ms, 14-bit) and raw encoder counts."""

    buttons: int
    timer_ms: int
    counts: tuple[int, ...]


def split14(value: int) -> bytes:
    """A 14-bit value as two 7-bit data bytes, high first."""
    if not 0 <= value < 1 << 14:
        raise ValueError(f"{value} does not fit in 14 bits")
    return bytes([(value >> 7) & 0x7F, value & 0x7F])


def join14(high: int, low: int) -> int:
    return ((high & 0x7F) << 7) | (low & 0x7F)


def encode_packet(packet: ArmPacket) -> bytes:
    data = bytes([packet.buttons & 0x7F]) + split14(packet.timer_ms & 0x3FFF)
    data += b"".join(split14(c) for c in packet.counts)
    return bytes([PACKET]) + data + bytes([sum(data) & 0x7F])


def decode_packet_data(data: bytes) -> ArmPacket:
    """An :class:`ArmPacket` from the data bytes after the 0xA0 marker (check byte included)."""
    if len(data) != PACKET_DATA_BYTES:
        raise ProtocolError(f"packet has {len(data)} data bytes, expected {PACKET_DATA_BYTES}")
    if any(b & 0x80 for b in data):
        raise ProtocolError("command byte inside a packet")
    if sum(data[:-1]) & 0x7F != data[-1]:
        raise ProtocolError("packet check byte mismatch")
    counts = tuple(join14(data[3 + 2 * i], data[4 + 2 * i]) for i in range(N_JOINTS))
    return ArmPacket(buttons=data[0], timer_ms=join14(data[1], data[2]), counts=counts)


def angles_to_counts(joints_rad: np.ndarray, bits: int = ENCODER_BITS) -> np.ndarray:
    """Encoder counts (0 .. 2^bits − 1) of joint angles in rad (any range; taken modulo 2π)."""
    full = 1 << bits
    return np.round(np.mod(np.asarray(joints_rad, dtype=float), 2 * np.pi) / (2 * np.pi) * full).astype(int) % full


def counts_to_angles(counts: Sequence[int] | np.ndarray, bits: int = ENCODER_BITS) -> np.ndarray:
    """Joint angles in rad, in [−π, π), of encoder counts."""
    angles = np.asarray(counts, dtype=float) * (2 * np.pi / (1 << bits))
    return np.mod(angles + np.pi, 2 * np.pi) - np.pi


def encode_string_reply(command: int, text: str) -> bytes:
    data = text.encode("ascii", errors="replace")
    if any(b & 0x80 or b == 0 for b in data):
        raise ValueError(f"reply text {text!r} must be printable 7-bit ASCII")
    return bytes([command]) + data + b"\x00"
