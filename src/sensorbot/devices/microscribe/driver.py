"""MicroScribe-style arm driver: sign-on, configuration, polled and streamed joint samples (§4.4.1).

The protocol is described in :mod:`sensorbot.devices.microscribe.codec`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from sensorbot.devices.link import DeviceError, LinkParameters, ProtocolError, SerialLink, open_link, with_retries
from sensorbot.devices.microscribe.codec import (
    ENCODER_BITS,
    N_JOINTS,
    PACKET,
    PACKET_DATA_BYTES,
    QUERY_RESOLUTION,
    REQUEST_PACKET,
    SIGN_ON,
    START_STREAM,
    STOP_STREAM,
    STRING_QUERIES,
    ArmPacket,
    counts_to_angles,
    decode_packet_data,
)
from sensorbot.registry import DEVICE
from sensorbot.registry.declare import declared

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArmSample:
    """A joint reading with device time unwrapped to seconds and host receive time (monotonic s)."""

    joints_rad: np.ndarray
    buttons: int
    device_time_s: float
    host_time_s: float


@DEVICE.register("microscribe")
@declared
class MicroScribeArm(LinkParameters):
    """Driver of a 5-joint MicroScribe-style arm over any pyserial URL.

    ``connect()`` signs on and reads the configuration (``info``, encoder bits); ``read_sample()``
    polls one packet; ``start_stream()`` / ``read_stream_sample()`` follow the arm's own rate.
    Corrupt packets are dropped and counted (``dropped_packets``), the reader resynchronises on the
    next top-bit byte (``resyncs``), and a lost port is reopened with backoff and the stream resumed.
    Besides ``baudrate``, its parameters are the link parameters (``url``, ``timeout_s``, ``retries``,
    ...) it inherits from :class:`~sensorbot.devices.link.LinkParameters`.
    """

    baudrate: int = 115200
    link: SerialLink | None = field(init=False, default=None, repr=False)
    info: dict[str, str] = field(init=False, default_factory=dict, repr=False)
    encoder_bits: list[int] = field(init=False, default_factory=list, repr=False)
    streaming: bool = field(init=False, default=False, repr=False)
    dropped_packets: int = field(init=False, default=0, repr=False)
    resyncs: int = field(init=False, default=0, repr=False)
    _timer_last: int | None = field(init=False, default=None, repr=False)
    _timer_wraps: int = field(init=False, default=0, repr=False)

    def connect(self) -> None:
        self.link = open_link(self.settings, self.baudrate)
        self._sign_on()

    def _sign_on(self) -> None:
        link = self._link()

        def begin() -> None:
            link.write(SIGN_ON)
            link.read_until(SIGN_ON)

        # A lost port is raised here, not reopened: the sign-on is what a reopened link reruns.
        with_retries(link, begin, "sign-on", self.retries, reconnect=False)
        for command, key in STRING_QUERIES.items():
            self.info[key] = self._query(command).decode("ascii", errors="replace")
        resolution = self._query(QUERY_RESOLUTION)
        if len(resolution) != 1 + resolution[0] or resolution[0] != N_JOINTS:
            raise ProtocolError(f"unexpected resolution reply {resolution!r}")
        self.encoder_bits = list(resolution[1:])

    def _link(self) -> SerialLink:
        assert self.link is not None, "call connect() first"
        return self.link

    def _query(self, command: int) -> bytes:
        link = self._link()

        def once() -> bytes:
            link.write(bytes([command]))
            reply = link.read_until(b"\x00")
            start = reply.rfind(bytes([command]))
            if start < 0 or any(b & 0x80 for b in reply[start + 1 : -1]):
                raise ProtocolError(f"bad reply to query 0x{command:02X}: {reply!r}")
            return reply[start + 1 : -1]

        return with_retries(link, once, f"query 0x{command:02X}", self.retries, reconnect=False)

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
        link = self._link()

        def once() -> ArmSample:
            link.write(bytes([REQUEST_PACKET]))
            return self._sample(self._read_packet())

        return with_retries(link, once, "packet request", self.retries, restore=self._restore)

    def start_stream(self) -> None:
        assert self.link is not None, "call connect() first"
        self.link.write(bytes([START_STREAM]))
        self.streaming = True

    def stop_stream(self) -> None:
        assert self.link is not None
        self.link.write(bytes([STOP_STREAM]))
        self.streaming = False
        self.link.drain()

    def read_stream_sample(self) -> ArmSample:
        """The next streamed sample; restarts the stream after a timeout and reconnects after a disconnect."""
        assert self.link is not None and self.streaming, "call start_stream() first"
        link = self.link
        return with_retries(
            link,
            lambda: self._sample(self._read_packet()),
            "streamed packet",
            self.retries,
            restore=self._restore,
            on_retry=lambda exc: link.write(bytes([START_STREAM])),
        )

    def _restore(self) -> None:
        """After a reopened port: sign on again and resume the stream if one was running."""
        self._sign_on()
        if self.streaming:
            self._link().write(bytes([START_STREAM]))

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
