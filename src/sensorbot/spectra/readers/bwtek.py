"""B&W Tek (BWSpec / BWRam) text exports, as in the ramanchada2 ``*_BW*`` folders (seed §3.5.2).

About 95 ``key;value`` header lines, then a ``;``-separated table with decimal commas whose header
row starts with ``Pixel;``. The spectrum is ``Raman Shift`` (cm⁻¹) against ``Dark Subtracted #1``
(counts); rows with a blank shift lie outside the calibrated range and are dropped.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from sensorbot.registry import READER
from sensorbot.registry.declare import declared
from sensorbot.spectra.model import Spectrum
from sensorbot.spectra.readers.base import SpectrumFileError, check_finite, merge_duplicates
from sensorbot.spectra.readers.text import read_lines

SIGNATURE = "File Version;BW"
# Header fields worth keeping as metadata: header key -> metadata name.
HEADER_FIELDS = {
    "File Version": "software",
    "Date": "date",
    "title": "title",
    "model": "model",
    "c code": "serial",
    "intigration times(ms)": "integration_time_ms",
    "average number": "n_averages",
    "laser_wavelength": "laser_wavelength_nm",
    "laser_powerlevel": "laser_power_percent",
}


def is_bwtek(first_line: str) -> bool:
    return first_line.lstrip("\ufeff").startswith(SIGNATURE)


@READER.register("bwtek")
@declared
class BWTekReader:
    """Read a B&W Tek export: ``x_column`` against ``y_column`` of the table after the header."""

    extensions = (".txt",)

    x_column: str = "Raman Shift"
    y_column: str = "Dark Subtracted #1"

    def read_arrays(self, path: Path | str) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
        path = Path(path)
        lines = read_lines(path)
        if not lines:
            raise SpectrumFileError(path, "empty file")
        if not is_bwtek(lines[0]):
            raise SpectrumFileError(path, f"not a B&W Tek export (first line does not start with {SIGNATURE!r})")
        table = next((i for i, line in enumerate(lines) if line.startswith("Pixel;")), None)
        if table is None:
            raise SpectrumFileError(path, "no data table (no line starting with 'Pixel;')")
        header = {}
        for line in lines[:table]:
            key, _, value = line.partition(";")
            header[key.strip()] = value.strip()
        columns = [c.strip() for c in lines[table].rstrip(";").split(";")]
        for col in (self.x_column, self.y_column):
            if col not in columns:
                raise SpectrumFileError(path, f"table has no column {col!r}; columns: {columns}", line=table + 1)
        body = lines[table + 1 :]
        # Most exports use decimal commas, some (e.g. BWSpec Neon files) decimal points.
        decimal = "," if body and "," in body[0] else "."
        frame = pd.read_csv(
            io.StringIO("\n".join(body)),
            sep=";",
            decimal=decimal,
            header=None,
            usecols=[columns.index(self.x_column), columns.index(self.y_column)],
            names=range(len(columns) + 1),
            skipinitialspace=True,
            na_values=[""],
        )
        x = frame[columns.index(self.x_column)]
        y = frame[columns.index(self.y_column)]
        for name, col in ((self.x_column, x), (self.y_column, y)):
            if col.dtype.kind not in "fiu":
                bad = int(np.flatnonzero(pd.to_numeric(col, errors="coerce").isna() & col.notna())[0])
                raise SpectrumFileError(path, f"{name}: {col.iloc[bad]!r} is not a number", line=table + bad + 2)
        keep = x.notna().to_numpy()
        xv, yv = x.to_numpy(np.float64)[keep], y.to_numpy(np.float64)[keep]
        check_finite(path, yv, self.y_column)
        w, v = merge_duplicates(path, xv, yv)
        if w.size < 2:
            raise SpectrumFileError(path, f"fewer than 2 rows with a {self.x_column!r} value")
        return w, v, header

    def read(self, path: Path | str) -> list[Spectrum]:
        path = Path(path)
        w, v, header = self.read_arrays(path)
        meta: dict[str, object] = {"source": str(path), "name": path.name, "format": "bwtek"}
        for key, name in HEADER_FIELDS.items():
            if key in header:
                value = header[key]
                try:
                    meta[name] = float(value.replace(",", ".")) if name.endswith(("_ms", "_nm", "_percent")) else value
                except ValueError:
                    meta[name] = value
        return [Spectrum(w, v, meta)]
