"""MicroScribe codec: 7-bit framing, 14-bit counts, check byte, angle conversion."""

import numpy as np
import pytest

from sensorbot.devices.link import ProtocolError
from sensorbot.devices.microscribe.codec import (
    PACKET,
    ArmPacket,
    angles_to_counts,
    counts_to_angles,
    decode_packet_data,
    encode_packet,
    join14,
    split14,
)


def test_only_the_marker_byte_has_the_top_bit():
    packet = encode_packet(ArmPacket(buttons=3, timer_ms=16383, counts=(0, 1, 8191, 8192, 16383)))
    assert packet[0] == PACKET
    assert all(b < 0x80 for b in packet[1:])
    assert len(packet) == 15


def test_14_bit_split_join_covers_the_range():
    for value in (0, 1, 127, 128, 8191, 16383):
        high, low = split14(value)
        assert high < 128 and low < 128 and join14(high, low) == value
    with pytest.raises(ValueError):
        split14(1 << 14)


def test_packet_round_trip_and_check_byte():
    packet = ArmPacket(buttons=1, timer_ms=1234, counts=(10, 200, 3000, 4000, 16000))
    data = encode_packet(packet)[1:]
    assert decode_packet_data(data) == packet
    damaged = bytearray(data)
    damaged[5] ^= 0x01
    with pytest.raises(ProtocolError):
        decode_packet_data(bytes(damaged))
    with pytest.raises(ProtocolError):
        decode_packet_data(data[:-1])


def test_angles_counts_resolution_and_wrap():
    angles = np.array([0.0, 1.0, -1.0, np.pi - 1e-3, -np.pi / 2])
    counts = angles_to_counts(angles)
    assert counts.min() >= 0 and counts.max() < 1 << 14
    # Half a count of a 14-bit encoder is the quantisation bound: pi / 2**14 rad.
    np.testing.assert_allclose(counts_to_angles(counts), angles, atol=np.pi / 2**14 + 1e-12)
    assert counts_to_angles([1 << 13])[0] == pytest.approx(-np.pi)
