"""MicroScribe-style 5-joint encoder arm (the seed's tracking arm, §4.4.1), its codec, driver and emulator.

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

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.link import DeviceDisconnected, DeviceError, DeviceTimeout, ProtocolError, SerialLink, open_link
from sensorbot.registry import DEVICE

log = logging.getLogger(__name__)

SIGN_ON = b"BEGIN"
QUERY_PRODUCT, QUERY_MODEL, QUERY_SERIAL, QUERY_VERSION, QUERY_COMMENT, QUERY_RESOLUTION = range(0xC0, 0xC6)
REQUEST_PACKET, START_STREAM, STOP_STREAM = 0x90, 0x91, 0x92
PACKET = 0xA0
N_JOINTS = 5
ENCODER_BITS = 14
PACKET_DATA_BYTES = 1 + 2 + 2 * N_JOINTS + 1
_STRING_QUERIES = {
    QUERY_PRODUCT: "product",
    QUERY_MODEL: "model",
    QUERY_SERIAL: "serial",
    QUERY_VERSION: "version",
    QUERY_COMMENT: "comment",
}


@dataclass(frozen=True)
class ArmPacket:
    """One decoded packet: pedal bits, device timer (ms, 14-bit) and raw encoder counts."""

    buttons: int
    timer_ms: int
    counts: tuple[int, ...]


@dataclass(frozen=True)
class ArmSample:
    """A joint reading with device time unwrapped to seconds and host receive time (monotonic s)."""

    joints_rad: np.ndarray
    buttons: int
    device_time_s: float
    host_time_s: float


# ---------------------------------------------------------------------------------------------- codec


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


# ------------------------------------------------------------------------------------------- emulator


@emulator("microscribe")
class MicroScribeEmulator(EmulatedDevice):
    """An arm that follows ``waypoints`` (``t_s``, ``joints_rad`` (5), optional ``buttons``) in time.

    Joints are linearly interpolated between waypoints; buttons hold the value of the last waypoint
    passed. ``loop`` repeats the trajectory. Time (the trajectory's and the packets' timer) counts from
    the first sign-on, when the arm is "switched on" by its host. Streams at ``stream_rate_hz``.
    """

    def __init__(
        self,
        waypoints: Sequence[Mapping[str, Any]] = ({"t_s": 0.0, "joints_rad": [0.0, 0.5, -0.5, 0.0, 0.3]},),
        loop: bool = False,
        stream_rate_hz: float = 200.0,
        product: str = "MicroScribe G2X (emulated)",
        model: str = "G2X",
        serial: str = "EMU00001",
        version: str = "1.0",
        comment: str = "sensorbot emulator",
    ) -> None:
        self.times = np.array([float(w["t_s"]) for w in waypoints])
        self.joints = np.array([w["joints_rad"] for w in waypoints], dtype=float)
        if self.joints.shape[1:] != (N_JOINTS,) or np.any(np.diff(self.times) <= 0):
            raise ValueError("waypoints need increasing t_s and 5 joints_rad each")
        self.buttons = [int(w.get("buttons", 0)) for w in waypoints]
        self.loop = loop
        self.stream_rate_hz = stream_rate_hz
        self.info = {"product": product, "model": model, "serial": serial, "version": version, "comment": comment}
        self.start = time.monotonic()
        self.started = False
        self.signed_on = False
        self.streaming = False
        self.next_packet = 0.0
        self._ascii = bytearray()

    def state(self, now: float) -> tuple[np.ndarray, int]:
        t = now - self.start
        if self.loop and self.times[-1] > 0:
            t = t % self.times[-1]
        joints = np.array([np.interp(t, self.times, self.joints[:, j]) for j in range(N_JOINTS)])
        index = int(np.searchsorted(self.times, t, side="right")) - 1
        return joints, self.buttons[max(index, 0)]

    def packet(self, now: float) -> bytes:
        joints, buttons = self.state(now)
        timer = int((now - self.start) * 1000) & 0x3FFF
        return encode_packet(ArmPacket(buttons, timer, tuple(int(c) for c in angles_to_counts(joints))))

    def feed(self, data: bytes, now: float) -> list[bytes]:
        replies: list[bytes] = []
        for byte in data:
            if byte & 0x80:
                self._ascii.clear()
                if self.signed_on:
                    replies += self._command(byte, now)
                continue
            # Data bytes from the host only matter as the sign-on text.
            self._ascii.append(byte)
            del self._ascii[: -len(SIGN_ON)]
            if bytes(self._ascii) == SIGN_ON:
                self._ascii.clear()
                if not self.started:
                    self.start, self.started = now, True
                self.signed_on, self.streaming = True, False
                replies.append(SIGN_ON)
        return replies

    def _command(self, byte: int, now: float) -> list[bytes]:
        if byte in _STRING_QUERIES:
            return [encode_string_reply(byte, self.info[_STRING_QUERIES[byte]])]
        if byte == QUERY_RESOLUTION:
            return [bytes([byte, N_JOINTS]) + bytes([ENCODER_BITS] * N_JOINTS) + b"\x00"]
        if byte == REQUEST_PACKET:
            return [self.packet(now)]
        if byte == START_STREAM:
            self.streaming, self.next_packet = True, now
        elif byte == STOP_STREAM:
            self.streaming = False
        return []

    def poll(self, now: float) -> list[bytes]:
        # Packets are sampled on the arm's own clock; a late poll sends the few it owes (a real arm's
        # UART would have sent them), a long stall drops the backlog.
        out: list[bytes] = []
        period = 1.0 / self.stream_rate_hz
        while self.streaming and now >= self.next_packet and len(out) < 5:
            out.append(self.packet(self.next_packet))
            self.next_packet += period
        if self.streaming and now - self.next_packet > 5 * period:
            self.next_packet = now
        return out

    def poll_interval_s(self) -> float | None:
        return 1.0 / self.stream_rate_hz if self.streaming else None

    def break_checksum(self, message: bytes) -> bytes:
        damaged = bytearray(message)
        damaged[-1] = (damaged[-1] + 1) & 0x7F
        return bytes(damaged)

    def on_disconnect(self) -> None:
        self.streaming = False
        self.signed_on = False
        self._ascii.clear()


# --------------------------------------------------------------------------------------------- driver


@DEVICE.register("microscribe")
class MicroScribeArm:
    """Driver of a 5-joint MicroScribe-style arm over any pyserial URL.

    ``connect()`` signs on and reads the configuration (``info``, encoder bits); ``read_sample()``
    polls one packet; ``start_stream()`` / ``read_stream_sample()`` follow the arm's own rate.
    Corrupt packets are dropped and counted (``dropped_packets``), the reader resynchronises on the
    next top-bit byte (``resyncs``), and a lost port is reopened with backoff and the stream resumed.
    """

    def __init__(
        self,
        url: str = "",
        baudrate: int = 115200,
        timeout_s: float = 0.5,
        retries: int = 3,
        reconnect_attempts: int = 8,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
    ) -> None:
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.url = url
        self.baudrate = baudrate
        self.timeout_s = timeout_s
        self.retries = retries
        self.reconnect_attempts = reconnect_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.link: SerialLink | None = None
        self.info: dict[str, str] = {}
        self.encoder_bits: list[int] = []
        self.streaming = False
        self.dropped_packets = 0
        self.resyncs = 0
        self._timer_last: int | None = None
        self._timer_wraps = 0

    def connect(self) -> None:
        self.link = open_link(self)
        self._sign_on()

    def _sign_on(self) -> None:
        assert self.link is not None
        for attempt in range(self.retries + 1):
            self.link.write(SIGN_ON)
            try:
                self.link.read_until(SIGN_ON)
                break
            except DeviceTimeout:
                if attempt == self.retries:
                    raise
        for command, key in _STRING_QUERIES.items():
            self.info[key] = self._query(command).decode("ascii", errors="replace")
        resolution = self._query(QUERY_RESOLUTION)
        if len(resolution) != 1 + resolution[0] or resolution[0] != N_JOINTS:
            raise ProtocolError(f"unexpected resolution reply {resolution!r}")
        self.encoder_bits = list(resolution[1:])

    def _query(self, command: int) -> bytes:
        assert self.link is not None
        last: DeviceError | None = None
        for _ in range(self.retries + 1):
            self.link.write(bytes([command]))
            try:
                reply = self.link.read_until(b"\x00")
                start = reply.rfind(bytes([command]))
                if start < 0 or any(b & 0x80 for b in reply[start + 1 : -1]):
                    raise ProtocolError(f"bad reply to query 0x{command:02X}: {reply!r}")
                return reply[start + 1 : -1]
            except (ProtocolError, DeviceTimeout) as exc:
                last = exc
                time.sleep(min(0.02, self.timeout_s))
                self.link.discard_input()
        raise DeviceTimeout(f"query 0x{command:02X}: no valid reply after {self.retries + 1} tries ({last})")

    def _read_packet(self) -> ArmPacket:
        """The next valid packet on the line, resynchronising on top-bit bytes; drops damaged ones."""
        assert self.link is not None
        while True:
            byte = self.link.read_exact(1)[0]
            if byte != PACKET:
                self.link.stats.discarded_bytes += 1
                continue
            data = self.link.read_exact(PACKET_DATA_BYTES)
            cut = next((i for i, b in enumerate(data) if b & 0x80), None)
            if cut is not None:
                # A new message started inside this packet: it was truncated; resume from there.
                self.resyncs += 1
                self.dropped_packets += 1
                self.link.unread(data[cut:])
                continue
            try:
                return decode_packet_data(bytes(data))
            except ProtocolError:
                self.dropped_packets += 1
                self.link.stats.protocol_errors += 1

    def _sample(self, packet: ArmPacket) -> ArmSample:
        if self._timer_last is not None and packet.timer_ms < self._timer_last:
            self._timer_wraps += 1
        self._timer_last = packet.timer_ms
        device_time = (self._timer_wraps * (1 << 14) + packet.timer_ms) / 1000.0
        bits = self.encoder_bits[0] if self.encoder_bits else ENCODER_BITS
        return ArmSample(counts_to_angles(packet.counts, bits), packet.buttons, device_time, time.monotonic())

    def read_sample(self) -> ArmSample:
        """Poll one packet (retrying a lost or damaged one; reconnecting if the port went away)."""
        assert self.link is not None, "call connect() first"
        for attempt in range(self.retries + 1):
            try:
                self.link.write(bytes([REQUEST_PACKET]))
                return self._sample(self._read_packet())
            except DeviceTimeout:
                self.link.discard_input()
                if attempt == self.retries:
                    raise
            except DeviceDisconnected:
                if attempt == self.retries:
                    raise
                self._recover()
        raise AssertionError("unreachable")

    def start_stream(self) -> None:
        assert self.link is not None, "call connect() first"
        self.link.write(bytes([START_STREAM]))
        self.streaming = True

    def stop_stream(self) -> None:
        assert self.link is not None
        self.link.write(bytes([STOP_STREAM]))
        self.streaming = False
        time.sleep(min(0.02, self.timeout_s))
        self.link.discard_input()

    def read_stream_sample(self) -> ArmSample:
        """The next streamed sample; restarts the stream after a timeout and reconnects after a disconnect."""
        assert self.link is not None and self.streaming, "call start_stream() first"
        for attempt in range(self.retries + 1):
            try:
                return self._sample(self._read_packet())
            except DeviceTimeout:
                if attempt == self.retries:
                    raise
                self.link.write(bytes([START_STREAM]))
            except DeviceDisconnected:
                if attempt == self.retries:
                    raise
                self._recover()
        raise AssertionError("unreachable")

    def _recover(self) -> None:
        assert self.link is not None
        log.warning("%s disconnected; reconnecting", self.url)
        self.link.reconnect()
        self._sign_on()
        if self.streaming:
            self.link.write(bytes([START_STREAM]))

    def close(self) -> None:
        if self.link is not None:
            if self.streaming and self.link.is_open:
                try:
                    self.link.write(bytes([STOP_STREAM]))
                except DeviceError:
                    log.debug("stop-stream on close failed; closing anyway")
            self.link.close()
            self.link = None
            self.streaming = False
