"""Two-column text spectra (wavenumber, intensity), the commonest instrument export (seed §3.5.2).

Separators tab, ``;``, ``,`` or whitespace; optional header lines before the data (``key: value``,
``key=value`` or ``key;value`` header lines become metadata); decimal commas; descending axes are
sorted; repeated wavenumbers are averaged with a warning. Errors name the file and the line: an empty
file, a single column, text in a numeric column, NaN/inf values, fewer than two points, or text after
the data has started.
"""

from __future__ import annotations

import io
import re
from dataclasses import field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import pandas as pd

from sensorbot.registry import READER
from sensorbot.registry.declare import Ge, declared
from sensorbot.spectra.model import Spectrum
from sensorbot.spectra.readers.base import SpectrumFileError, merge_duplicates

_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.IGNORECASE)
_META = re.compile(r"^\s*([^:=;\t]{1,80}?)\s*[:=;\t]\s*(.*?)\s*$")


def read_lines(path: Path) -> list[str]:
    """The file's lines (UTF-8, else Latin-1), without line ends."""
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.splitlines()


def split_fields(line: str, sep: str | None) -> list[str]:
    stripped = line.strip()
    if sep is None:
        return stripped.split()
    return [f.strip() for f in stripped.split(sep)]


def guess_layout(line: str) -> tuple[str | None, str]:
    """``(separator, decimal mark)`` from one data line; a comma is a decimal mark unless it separates."""
    decimal = "," if "," in line else "."
    for sep in ("\t", ";"):
        if sep in line:
            return sep, decimal
    if len(line.split()) >= 2:
        return None, decimal
    if "," in line:
        return ",", "."
    return None, "."


def is_numeric_row(fields: list[str], n: int) -> bool:
    return len(fields) >= n and all(_NUMBER.match(f) for f in fields[:n])


def header_metadata(lines: list[str]) -> dict[str, str]:
    """``key: value`` pairs of header lines (others are ignored)."""
    meta = {}
    for line in lines:
        m = _META.match(line)
        if m and m.group(2):
            meta[m.group(1).strip()] = m.group(2).strip()
    return meta


@READER.register("text")
@declared
class TextReader:
    """Two-column text: ``x_column`` wavenumbers (cm⁻¹), ``y_column`` intensities.

    ``sep`` None detects tab / ``;`` / whitespace / ``,``; ``decimal`` None accepts a decimal comma
    unless ``,`` is the separator. ``header_lines`` None takes the leading non-numeric lines (at most
    ``max_header_lines``) as the header; a number fixes it, and any further non-numeric line is an error.
    """

    extensions = (".txt", ".dat", ".csv", ".tsv", ".xy")

    sep: Literal["\t", ";", ",", " ", "whitespace"] | None = None
    decimal: Literal[".", ","] | None = None
    header_lines: Annotated[int, Ge(0)] | None = None
    max_header_lines: int = 200
    x_column: Annotated[int, Ge(0)] = 0
    y_column: Annotated[int, Ge(0)] = 1

    def check_relations(self) -> None:
        if self.x_column == self.y_column:
            raise ValueError(f"x_column ({self.x_column}) and y_column ({self.y_column}) must be distinct and >= 0")

    def _layout(self, line: str) -> tuple[str | None, str]:
        sep, decimal = guess_layout(line)
        if self.sep is not None:
            sep = None if self.sep in (" ", "whitespace") else self.sep
            decimal = "." if sep == "," or "," not in line else ","
        return sep, self.decimal or decimal

    def read_arrays(self, path: Path | str) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
        """``(wavenumbers, intensities, header metadata)``, ascending, duplicates averaged."""
        path = Path(path)
        lines = read_lines(path)
        if not any(line.strip() for line in lines):
            raise SpectrumFileError(path, "empty file")
        need = max(self.x_column, self.y_column) + 1
        if self.header_lines is not None:
            start = self.header_lines
            if start >= len(lines):
                raise SpectrumFileError(path, f"no data after the {start} header lines")
        else:
            start = next(
                (
                    i
                    for i, line in enumerate(lines[: self.max_header_lines + 1])
                    if line.strip() and is_numeric_row(split_fields(line, self._layout(line)[0]), need)
                ),
                None,
            )
            if start is None:
                index = next(i for i, line in enumerate(lines) if line.strip())
                fields = split_fields(lines[index], self._layout(lines[index])[0])
                if len(fields) < need and all(_NUMBER.match(f) for f in fields):
                    raise SpectrumFileError(path, f"only {len(fields)} column(s); need {need}", line=index + 1)
                raise SpectrumFileError(
                    path, f"no numeric data with {need} columns in the first {self.max_header_lines + 1} lines"
                )
        sep, decimal = self._layout(lines[start])
        data = lines[start:]
        while data and not data[-1].strip():
            data.pop()
        x, y = self._parse(path, data, start, sep, decimal, need)
        if not np.all(np.isfinite(x)):
            row = int(np.flatnonzero(~np.isfinite(x))[0])
            raise SpectrumFileError(path, "wavenumber is NaN or inf", line=start + row + 1)
        if not np.all(np.isfinite(y)):
            row = int(np.flatnonzero(~np.isfinite(y))[0])
            raise SpectrumFileError(path, "intensity is NaN or inf", line=start + row + 1)
        w, v = merge_duplicates(path, x, y)
        if w.size < 2:
            raise SpectrumFileError(path, f"a spectrum needs at least 2 points, got {w.size}")
        return w, v, header_metadata(lines[:start])

    def _parse(
        self, path: Path, data: list[str], start: int, sep: str | None, decimal: str, need: int
    ) -> tuple[np.ndarray, np.ndarray]:
        try:
            frame = pd.read_csv(
                io.StringIO("\n".join(data)),
                sep=r"\s+" if sep is None else sep,
                decimal=decimal,
                header=None,
                usecols=[self.x_column, self.y_column],
                skip_blank_lines=False,
                engine="c",
            )
        except (pd.errors.ParserError, ValueError) as exc:
            self._find_bad_line(path, data, start, sep, decimal, need)
            raise SpectrumFileError(path, f"cannot parse the data block starting at line {start + 1}: {exc}") from None
        x = frame[self.x_column]
        y = frame[self.y_column]
        if x.dtype.kind not in "fiu" or y.dtype.kind not in "fiu" or x.isna().any():
            self._find_bad_line(path, data, start, sep, decimal, need)
            x, y = pd.to_numeric(x, errors="coerce"), pd.to_numeric(y, errors="coerce")
        return x.to_numpy(np.float64), y.to_numpy(np.float64)

    def _find_bad_line(self, path: Path, data: list[str], start: int, sep: str | None, decimal: str, need: int) -> None:
        """Raise for the first data line that is not ``need`` numbers (slow path, errors only)."""
        for i, line in enumerate(data):
            fields = split_fields(line, sep)
            if not line.strip():
                raise SpectrumFileError(path, "blank line inside the data block", line=start + i + 1)
            if len(fields) < need:
                raise SpectrumFileError(
                    path, f"{len(fields)} column(s) where {need} are needed: {line.strip()[:60]!r}", line=start + i + 1
                )
            for f in (fields[self.x_column], fields[self.y_column]):
                ok = _NUMBER.match(f) and (("," not in f) if decimal == "." else ("." not in f))
                if not ok:
                    raise SpectrumFileError(path, f"{f!r} is not a number", line=start + i + 1)

    def read(self, path: Path | str) -> list[Spectrum]:
        path = Path(path)
        w, v, _ = self.read_arrays(path)
        return [Spectrum(w, v, {"source": str(path), "name": path.name, "format": "text"})]


@READER.register("horiba")
@declared
class HoribaReader(TextReader):
    """Horiba LabSpec two-column tab-separated exports (e.g. the ramanchada2 ``*_Ho*`` folders)."""

    # LabSpec always writes two tab-separated columns with a '.' decimal: only the header is a parameter
    sep: Literal["\t", ";", ",", " ", "whitespace"] | None = field(default="\t", init=False)
    decimal: Literal[".", ","] | None = field(default=".", init=False)
    max_header_lines: int = field(default=200, init=False)
    x_column: int = field(default=0, init=False)
    y_column: int = field(default=1, init=False)

    def read(self, path: Path | str) -> list[Spectrum]:
        path = Path(path)
        w, v, meta = self.read_arrays(path)
        return [Spectrum(w, v, {"source": str(path), "name": path.name, "format": "horiba", **meta})]
