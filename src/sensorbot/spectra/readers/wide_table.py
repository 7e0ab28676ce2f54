"""Wide tables: one wavenumber column and one column per spectrum (e.g. the RaMPP CSVs), seed §3.5.2.

The separator is detected from the header line (``;``, tab, ``,``) unless given. A trailing separator
(an empty, unnamed last column) is ignored; a column with fewer values than the axis (mixed lengths),
text in a numeric cell, or NaN/inf values are errors naming the file and line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sensorbot.registry import READER
from sensorbot.registry.declare import declared
from sensorbot.spectra.model import Spectrum
from sensorbot.spectra.readers.base import SpectrumFileError, merge_duplicates

SEPARATORS = (";", "\t", ",")


def sniff_separator(path: Path, line: str) -> str:
    counts = {sep: line.count(sep) for sep in SEPARATORS}
    sep = max(counts, key=counts.get)
    if counts[sep] == 0:
        raise SpectrumFileError(path, "header has no ';', tab or ',' separator: not a wide table", line=1)
    return sep


@READER.register("wide_table")
@declared
class WideTableReader:
    """Read a wide table: ``axis_column`` holds wavenumbers (cm⁻¹), every other column a spectrum.

    ``sep`` None means detect; ``decimal`` is the decimal mark. Each spectrum's metadata gets
    ``source`` (file name) and ``name`` (its column header, stripped of blanks).
    """

    extensions = (".csv", ".tsv")

    sep: str | None = None
    decimal: str = "."
    axis_column: str | None = None

    def check_relations(self) -> None:
        if self.sep is not None and len(self.sep) != 1:
            raise ValueError(f"sep must be one character, got {self.sep!r}")

    def read_frame(self, path: Path | str) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """``(wavenumbers (p,), intensities (p, n_spectra), column names)``, axis ascending."""
        path = Path(path)
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            header = fh.readline()
        if not header.strip():
            raise SpectrumFileError(path, "empty file (no header line)")
        sep = self.sep or sniff_separator(path, header)
        frame = pd.read_csv(path, sep=sep, decimal=self.decimal, encoding="utf-8-sig", skipinitialspace=True)
        frame.columns = [str(c).strip() for c in frame.columns]
        unnamed = [c for c in frame.columns if c.startswith("Unnamed:") and frame[c].isna().all()]
        frame = frame.drop(columns=unnamed)
        if frame.shape[1] < 2:
            raise SpectrumFileError(
                path, f"needs an axis column and at least one spectrum column, got {frame.shape[1]}"
            )
        if len(frame) < 2:
            raise SpectrumFileError(path, f"needs at least 2 data rows (points), got {len(frame)}")
        axis_col = self.axis_column or frame.columns[0]
        if axis_col not in frame.columns:
            raise SpectrumFileError(path, f"no axis column {axis_col!r}; columns: {', '.join(frame.columns[:10])}")
        names = [c for c in frame.columns if c != axis_col]
        for col in [axis_col, *names]:
            if frame[col].dtype.kind not in "fiu":
                converted = pd.to_numeric(frame[col], errors="coerce")
                bad = np.flatnonzero(converted.isna().to_numpy() & frame[col].notna().to_numpy())
                if bad.size:
                    raise SpectrumFileError(
                        path,
                        f"column {col!r}: {frame[col].iloc[bad[0]]!r} is not a number",
                        line=int(bad[0]) + 2,
                    )
                frame[col] = converted
        values = frame[[axis_col, *names]].to_numpy(dtype=np.float64)
        missing = np.isnan(values)
        if missing.any():
            col, row = np.argwhere(missing.T)[0]
            count = int((~missing[:, col]).sum())
            name = [axis_col, *names][col]
            raise SpectrumFileError(
                path,
                f"column {name!r} has {count} values where the table has {len(frame)} rows "
                "(mixed lengths or an empty cell)",
                line=int(row) + 2,
            )
        infinite = ~np.isfinite(values)
        if infinite.any():
            row, col = np.argwhere(infinite)[0]
            raise SpectrumFileError(path, f"column {[axis_col, *names][col]!r} holds inf", line=int(row) + 2)
        w, y = merge_duplicates(path, values[:, 0], values[:, 1:])
        if w.size < 2:
            raise SpectrumFileError(path, "a spectrum needs at least 2 distinct wavenumbers")
        return w, y, names

    def read(self, path: Path | str) -> list[Spectrum]:
        w, y, names = self.read_frame(path)
        source = Path(path).name
        return [Spectrum(w, y[:, j], {"source": source, "name": n}) for j, n in enumerate(names)]
