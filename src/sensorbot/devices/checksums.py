"""Checksums of the device protocols (crcmod's C implementation)."""

from __future__ import annotations

import crcmod

crc16_arc = crcmod.mkCrcFun(0x18005, rev=True, initCrc=0x0000, xorOut=0x0000)
"""CRC-16/ARC (polynomial 0x8005 reflected, init 0): NDI's checksum. Check value of b'123456789': 0xBB3D."""
