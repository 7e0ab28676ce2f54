"""MicroScribe-style arm emulator: an arm following a trajectory, speaking the codec's protocol (§4.4.1).

The protocol is described in :mod:`sensorbot.devices.microscribe.codec`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.microscribe.codec import (
    ENCODER_BITS,
    N_JOINTS,
    QUERY_RESOLUTION,
    REQUEST_PACKET,
    SIGN_ON,
    START_STREAM,
    STOP_STREAM,
    STRING_QUERIES,
    ArmPacket,
    angles_to_counts,
    encode_packet,
    encode_string_reply,
)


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
        if byte in STRING_QUERIES:
            return [encode_string_reply(byte, self.info[STRING_QUERIES[byte]])]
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
