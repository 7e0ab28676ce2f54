"""NDI codec: documented checksums and replies, round trips, and rejection of damaged frames."""

import struct

import numpy as np
import pytest

from sensorbot.devices.checksums import crc16_arc
from sensorbot.devices.link import ProtocolError
from sensorbot.devices.polaris.codec import (
    NdiError,
    ToolFrame,
    decode_bx_body,
    decode_bx_header,
    decode_command,
    decode_reply,
    decode_tx,
    encode_bx,
    encode_command,
    encode_reply,
    encode_tx,
)


def crc16_arc_bitwise(data: bytes) -> int:
    """Independent bit-by-bit CRC-16/ARC (reflected polynomial 0xA001, init 0)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def test_crc16_arc_catalogue_check_value_and_bitwise_oracle():
    assert crc16_arc(b"123456789") == 0xBB3D  # the CRC catalogue's check value for CRC-16/ARC
    rng = np.random.default_rng(1)
    for n in (0, 1, 7, 100):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc16_arc(data) == crc16_arc_bitwise(data)


def test_replies_match_the_ndi_documentation_strings():
    # "OKAYA896<CR>" and "RESETBE6F<CR>" are the replies printed in NDI's API guide.
    assert encode_reply("OKAY") == b"OKAYA896\r"
    assert encode_reply("RESET") == b"RESETBE6F\r"
    assert decode_reply(b"OKAYA896\r") == "OKAY"


def test_command_round_trip_and_space_form():
    assert decode_command(encode_command("PENA", "01D")) == ("PENA", "01D")
    assert decode_command(b"TSTART \r") == ("TSTART", "")
    with pytest.raises(NdiError) as err:
        decode_command(b"PINIT:01" + b"0000\r")
    assert err.value.code == 0x04


def test_error_reply_and_bad_crc_are_distinguished():
    with pytest.raises(NdiError) as err:
        decode_reply(encode_reply("ERROR0C"))
    assert err.value.code == 0x0C
    damaged = bytearray(encode_reply("OKAY"))
    damaged[1] ^= 0x01
    with pytest.raises(ProtocolError):
        decode_reply(bytes(damaged))
    with pytest.raises(ProtocolError):
        decode_reply(b"OKA")


TOOLS = [
    ToolFrame(1, "valid", (0.5, 0.5, -0.5, 0.5), (12.34, -567.89, -1500.25), 0.1234, 0x31, 1234),
    ToolFrame(2, "missing", port_status=0x31, frame=1234),
    ToolFrame(3, "disabled"),
]


def test_tx_layout_and_round_trip():
    text = encode_tx(TOOLS, system_status=0x0001)
    # Field widths from the API guide: q (sign + 5 digits), t (sign + 6 digits), error, port, frame.
    assert text.startswith("0301+05000+05000-05000+05000+001234-056789-150025+01234000000310000")
    tools, status = decode_tx(text)
    assert status == 1
    assert tools[1] == TOOLS[1] and tools[2] == TOOLS[2]
    np.testing.assert_allclose(tools[0].position_mm, TOOLS[0].position_mm, atol=0.005)
    np.testing.assert_allclose(tools[0].quaternion, TOOLS[0].quaternion, atol=5e-5)
    with pytest.raises(ProtocolError):
        decode_tx(text[:-3])


def test_bx_layout_round_trip_and_corruption():
    reply = encode_bx(TOOLS, system_status=0)
    assert reply[:2] == b"\xc4\xa5"
    length = decode_bx_header(reply[:6])
    assert length == len(reply) - 8
    # Body layout: count, then handle/status; the valid tool carries 8 little-endian float32.
    body = reply[6:-2]
    assert body[0] == 3 and body[1:3] == b"\x01\x01"
    np.testing.assert_allclose(struct.unpack_from("<8f", body, 3)[4:7], TOOLS[0].position_mm, rtol=1e-6)
    tools, _ = decode_bx_body(reply[6:])
    assert [t.status for t in tools] == ["valid", "missing", "disabled"]
    assert tools[0].frame == 1234
    for position in (6, 12, len(reply) - 3):
        damaged = bytearray(reply)
        damaged[position] ^= 0x10
        with pytest.raises(ProtocolError):
            decode_bx_body(bytes(damaged[6:]))
    with pytest.raises(ProtocolError):
        decode_bx_header(b"\xc4\xa5" + reply[2:4] + b"\x00\x00")


def test_tool_matrix_is_a_rotation_and_nan_when_missing():
    matrix = TOOLS[0].matrix()
    np.testing.assert_allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(matrix[:3, 3], TOOLS[0].position_mm)
    assert np.isnan(TOOLS[1].matrix()).all()
