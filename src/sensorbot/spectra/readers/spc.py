"""Thermo Galactic SPC files (seed §3.5.2: instrument formats), new format through spc-io, old format by hand.

New-format files (version byte 0x4B, LSB first) are decoded by the maintained ``spc-io`` library's
low-level :class:`spc_io.SpcRaw` (its sub-files in file order). What the SPC specification says and
this module relies on:

- Y values are IEEE float32 when the exponent is 0x80, else 32-bit (or, with ``TSPREC``, 16-bit)
  integers scaled by ``2**(exp - 32)`` (``2**(exp - 16)``).
- X values are *always* IEEE float32 when stored (``TXVALS``): a global array after the main header,
  or, with ``TXYXYS``, one per sub-file after its sub-header. The exponent never applies to X. (This
  is where another reader goes wrong on ``m_xyxy.spc``: it decodes those X floats as scaled integers.)
- Without ``TXVALS`` the axis is even: ``fnpts`` points from ``ffirst`` to ``flast``.
- Multi-file (``TMULTI``): Z of each sub-file from ``subfirst`` (ordered/uneven Z, ``TORDRD``) or
  evenly from the first sub-file and ``fzinc``; W planes from ``fwplanes``/``fwinc``/``subwlevel``.

spc-io refuses the old format (version 0x4D), so it is decoded here (hand-written because no maintained
Python library reads it): a 256-byte header whose last 32 bytes are the first sub-file's header,
float32 ``onpts``/``ofirst``/``olast``, the first sub-file's Y right after the header and every further
sub-file as a 32-byte sub-header plus Y; Y are 32-bit integers stored as two little-endian 16-bit words,
high word first, scaled by ``2**(exp - 32)`` with the main exponent (single file) or each sub-file's.

A file whose log block is truncated but whose data are complete is read with the log ignored (and a
warning); truncated sub-file data, MSB-first files, random-Z files and NaN/inf values are refused with
a :class:`SpectrumFileError` saying why.
"""

from __future__ import annotations

import io
import logging
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorbot.registry import READER
from sensorbot.spectra.model import Spectrum
from sensorbot.spectra.readers.base import SpectrumFileError, merge_duplicates

log = logging.getLogger(__name__)

NEW_LSB, NEW_MSB, OLD = 0x4B, 0x4C, 0x4D
MAIN_HEADER_BYTES = 512
OLD_HEADER_BYTES = 256
SUB_HEADER_BYTES = 32
OLD_HEADER = struct.Struct("<BBhfffBBhBBBB8sHH28s130s30s32s")
SUB_HEADER = struct.Struct("<BbHfffIIf4s")


@dataclass
class SpcContents:
    """The decoded sub-files of one SPC file, in file order, before sorting into spectra.

    ``x[i]`` and ``y[i]`` are sub-file ``i``'s axis (as stored, float64 from float32 or the even axis)
    and values; ``sub_metadata[i]`` its z, w, index; ``metadata`` the file-level header fields.
    """

    x: list[np.ndarray]
    y: list[np.ndarray]
    metadata: dict[str, Any]
    sub_metadata: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _unit(enum_type: Any, code: int) -> str:
    return str(enum_type._enums_.get(code, f"code {code}"))


def _text(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("latin-1").strip()


def _log_text(raw: bytes) -> dict[str, str]:
    """``key=value`` lines of the log block (split on the first ``=``; other lines are skipped)."""
    pairs = {}
    for line in re.split(rb"[\r\n]+", raw.split(b"\0", 1)[0]):
        key, sep, value = line.partition(b"=")
        if sep and key.strip():
            pairs[key.decode("latin-1").strip()] = value.decode("latin-1").strip()
    return pairs


def read_spc_contents(path: Path | str) -> SpcContents:
    """Decode every sub-file of an SPC file (new format via spc-io, old format by hand)."""
    path = Path(path)
    data = path.read_bytes()
    if len(data) < 2:
        raise SpectrumFileError(path, f"not an SPC file: {len(data)} bytes")
    version = data[1]
    if version == OLD:
        return _read_old(path, data)
    if version == NEW_MSB:
        raise SpectrumFileError(path, "SPC new format with MSB-first byte order (0x4C) is not supported")
    if version != NEW_LSB:
        raise SpectrumFileError(path, f"not an SPC file: version byte 0x{version:02X} (expected 0x4B or 0x4D)")
    return _read_new(path, data)


def _read_new(path: Path, data: bytes) -> SpcContents:
    from spc_io import SpcRaw
    from spc_io.low_level.headers.fxytype import Fxtype, Fytype

    if len(data) < MAIN_HEADER_BYTES:
        raise SpectrumFileError(path, f"truncated: {len(data)} bytes, the SPC main header alone is 512")
    warnings = []
    try:
        raw = SpcRaw.from_bytes_io(io.BytesIO(data))
    except NotImplementedError as exc:
        raise SpectrumFileError(path, f"unsupported SPC variant: {exc}") from None
    except ValueError as exc:
        flogoff = struct.unpack_from("<I", data, 248)[0]
        if not flogoff:
            raise SpectrumFileError(path, f"truncated sub-file data ({exc})") from None
        # Retry without the log block: if the data then decode, only the log is damaged.
        patched = bytearray(data)
        patched[248:252] = b"\0\0\0\0"
        try:
            raw = SpcRaw.from_bytes_io(io.BytesIO(bytes(patched[:flogoff])))
        except (ValueError, NotImplementedError) as exc2:
            raise SpectrumFileError(path, f"truncated sub-file data ({exc2})") from None
        warnings.append(f"log block at byte {flogoff} is truncated ({exc}); log ignored, data read")
        log.warning("%s: %s", path, warnings[-1])
    hdr = raw.main_header
    flags = hdr.ftflgs
    if flags.TMULTI and flags.TRANDM:
        raise SpectrumFileError(path, "multi-file SPC with random Z order (TRANDM) is not supported")
    global_x = None
    if not flags.TXYXYS:
        if flags.TXVALS:
            global_x = np.ctypeslib.as_array(raw._xarray).astype(np.float64)
        else:
            global_x = np.linspace(hdr.ffirst, hdr.flast, hdr.fnpts)
    xs, ys, subs = [], [], []
    for i, sub in enumerate(raw.subs):
        x = global_x if global_x is not None else sub.xarray.astype(np.float64)
        y = np.asarray(sub.yarray, dtype=np.float64)
        if x is None or len(x) != len(y):
            raise SpectrumFileError(path, f"sub-file {i}: {0 if x is None else len(x)} x for {len(y)} y values")
        xs.append(x)
        ys.append(y)
        subs.append(
            {
                "sub_index": i,
                "z": float(sub.z) if sub.z is not None else None,
                "w": float(sub.w) if sub.w is not None else None,
                "scans": int(sub.header.subscan),
            }
        )
    log_text = {}
    if raw.log_book is not None and hasattr(raw.log_book, "txt"):
        log_text = _log_text(bytes(raw.log_book.txt))
    metadata = {
        "format": "spc",
        "spc_version": "new",
        "x_unit": _unit(Fxtype, int(struct.unpack_from("<B", data, 28)[0])),
        "y_unit": _unit(Fytype, int(struct.unpack_from("<B", data, 29)[0])),
        "z_unit": _unit(Fxtype, int(struct.unpack_from("<B", data, 30)[0])),
        "experiment": int(struct.unpack_from("<B", data, 2)[0]),
        "comment": _text(bytes(hdr.fcmnt)),
        "instrument": _text(bytes(hdr.fsource)),
        "resolution": _text(bytes(hdr.fres)),
        "n_subfiles": len(raw.subs),
        **{f"log_{k}": v for k, v in log_text.items()},
    }
    return SpcContents(xs, ys, metadata, subs, warnings)


def _old_y(path: Path, data: bytes, offset: int, npts: int, exp: int, sub: int) -> np.ndarray:
    end = offset + 4 * npts
    if end > len(data):
        raise SpectrumFileError(
            path, f"truncated: sub-file {sub} needs bytes {offset}..{end} but the file has {len(data)}"
        )
    words = np.frombuffer(data, dtype="<u2", count=2 * npts, offset=offset).reshape(npts, 2).astype(np.uint32)
    values = ((words[:, 0] << 16) | words[:, 1]).view(np.int32)
    return values.astype(np.float64) * 2.0 ** (exp - 32)


def _read_old(path: Path, data: bytes) -> SpcContents:
    from spc_io.low_level.headers.fxytype import Fxtype, Fytype

    if len(data) < OLD_HEADER_BYTES:
        raise SpectrumFileError(path, f"truncated: {len(data)} bytes, the old SPC header alone is 256")
    (flags, _v, oexp, onpts, ofirst, olast, xtype, ytype, *_d, res, _pk, _ns, _sp, cmnt, _cat, sub0) = (
        OLD_HEADER.unpack_from(data)
    )
    npts = int(onpts)
    if npts < 1 or npts != onpts:
        raise SpectrumFileError(path, f"old SPC header: invalid number of points {onpts}")
    if flags & 0x01:
        raise SpectrumFileError(path, "old SPC format with 16-bit Y values is not supported")
    multi = bool(flags & 0x04)
    x = np.linspace(ofirst, olast, npts)
    xs, ys, subs = [], [], []
    header, offset, i = sub0, OLD_HEADER_BYTES, 0
    while True:
        _f, subexp, subindx, subfirst, *_rest = SUB_HEADER.unpack(header)
        # 0x80 as an exponent means float Y in the new format; the old format has no float Y.
        exp = subexp if multi else oexp
        ys.append(_old_y(path, data, offset, npts, exp, i))
        xs.append(x)
        subs.append({"sub_index": i, "z": float(subfirst) if multi else None, "w": None, "scans": 0})
        offset += 4 * npts
        i += 1
        if not multi or offset >= len(data):
            break
        if offset + SUB_HEADER_BYTES > len(data):
            raise SpectrumFileError(path, f"truncated: sub-file {i} header at byte {offset} is incomplete")
        header = data[offset : offset + SUB_HEADER_BYTES]
        offset += SUB_HEADER_BYTES
    metadata = {
        "format": "spc",
        "spc_version": "old",
        "x_unit": _unit(Fxtype, xtype),
        "y_unit": _unit(Fytype, ytype),
        "z_unit": None,
        "experiment": None,
        "comment": _text(cmnt),
        "instrument": "",
        "resolution": _text(res),
        "n_subfiles": len(ys),
    }
    return SpcContents(xs, ys, metadata, subs)


@READER.register("spc")
class SpcReader:
    """Read an SPC file: one spectrum per sub-file, axis sorted ascending (repeated x averaged).

    Metadata: ``source``, ``name`` (file name, ``#k`` per sub-file of a multi-file), ``sub_index``,
    ``z``, ``w``, units, comment, instrument and the log block's ``key=value`` pairs as ``log_<key>``.
    """

    extensions = (".spc",)

    def read(self, path: Path | str) -> list[Spectrum]:
        path = Path(path)
        contents = read_spc_contents(path)
        spectra = []
        multi = len(contents.y) > 1
        for x, y, sub in zip(contents.x, contents.y, contents.sub_metadata, strict=True):
            if not np.all(np.isfinite(y)):
                raise SpectrumFileError(path, f"sub-file {sub['sub_index']}: Y values contain NaN or inf")
            w, v = merge_duplicates(path, x, y)
            if w.size < 2:
                raise SpectrumFileError(path, f"sub-file {sub['sub_index']}: fewer than 2 distinct x values")
            name = f"{path.name}#{sub['sub_index']}" if multi else path.name
            spectra.append(Spectrum(w, v, {**contents.metadata, **sub, "source": str(path), "name": name}))
        return spectra
