"""Export spectra as text: a wide table that SPSS, Excel and R read, or one two-column file each (seed §3.5.2).

Layout (tab-delimited ``.tsv``/``.txt`` or comma-separated ``.csv``)::

    spectrum    <name 1>  <name 2>  ...      <- header row: one column per spectrum
    label       PS        PA        ...      <- metadata header block: one row per field
    water       FW        SW        ...
    400.0       0.123     0.456     ...      <- then one row per wavenumber (cm^-1)

The first column holds the field names, then the wavenumbers. In R:
``read.delim(f, skip = 1 + n_meta, header = FALSE)`` for the numbers, ``read.delim(f, nrows = n_meta)`` for
the block; in pandas :func:`read_wide` does both. ``metadata_header=False`` writes the header row and the
numbers only (a plain matrix for any program). :func:`write_spectrum_files` writes one two-column
(wavenumber, intensity) file per spectrum, the seed's working format (e.g. to convert SPC files, or to
copy spectra found in the library to a local folder and group them).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sensorbot.spectra.model import SpectralSet, Spectrum

HEADER_CELL = "spectrum"


def _separator(path: Path, sep: str | None) -> str:
    if sep is not None:
        return sep
    return "," if path.suffix.lower() == ".csv" else "\t"


def spectrum_names(data: SpectralSet) -> list[str]:
    """Unique column names: the ``name`` metadata where present, made unique with ``#k``; else ``s<i>``."""
    if "name" in data.metadata.columns:
        raw = [str(n) if pd.notna(n) and str(n) else f"s{i}" for i, n in enumerate(data.metadata["name"])]
    else:
        raw = [f"s{i}" for i in range(len(data))]
    seen: dict[str, int] = {}
    names = []
    for n in raw:
        seen[n] = seen.get(n, 0) + 1
        names.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return names


def export_wide(
    data: SpectralSet,
    path: str | Path,
    sep: str | None = None,
    metadata_fields: Sequence[str] | None = None,
    metadata_header: bool = True,
    float_format: str = "%.10g",
) -> Path:
    """Write ``data`` wide (one column per spectrum) with the metadata header block; returns the path.

    ``metadata_fields`` chooses the metadata rows (default: ``label`` then every metadata column except
    ``name``, which is the header row).
    """
    path = Path(path)
    sep = _separator(path, sep)
    names = spectrum_names(data)
    fields = (
        list(metadata_fields)
        if metadata_fields is not None
        else [
            "label",
            *[c for c in data.metadata.columns if c != "name"],
        ]
    )
    unknown = [f for f in fields if f != "label" and f not in data.metadata.columns]
    if unknown:
        raise ValueError(f"no metadata field(s) {unknown}; fields: {['label', *data.metadata.columns]}")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, delimiter=sep, lineterminator="\n")
        writer.writerow([HEADER_CELL, *names])
        if metadata_header:
            for f in fields:
                values = data.labels if f == "label" else data.metadata[f].to_numpy()
                writer.writerow(
                    [f, *["" if v is None or (isinstance(v, float) and np.isnan(v)) else v for v in values]]
                )
        block = np.column_stack([data.wavenumbers, data.intensities.T])
        np.savetxt(fh, block, delimiter=sep, fmt=float_format)
    return path


def read_wide(path: str | Path, sep: str | None = None) -> SpectralSet:
    """Read back a file written by :func:`export_wide` (metadata values come back as text)."""
    path = Path(path)
    sep = _separator(path, sep)
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh, delimiter=sep))
    if not rows or rows[0][0] != HEADER_CELL:
        raise ValueError(f"{path}: not a sensorbot wide export (first cell is not {HEADER_CELL!r})")
    names = rows[0][1:]

    def is_number(cell: str) -> bool:
        try:
            float(cell)
        except ValueError:
            return False
        return True

    n_meta = next(i for i, r in enumerate(rows[1:]) if is_number(r[0]))
    meta_rows = rows[1 : 1 + n_meta]
    numbers = np.array([[float(c) for c in r] for r in rows[1 + n_meta :]])
    meta = pd.DataFrame({r[0]: r[1:] for r in meta_rows})
    labels = meta.pop("label").to_numpy() if "label" in meta.columns else None
    meta.insert(0, "name", names)
    return SpectralSet.from_numpy(numbers[:, 0], numbers[:, 1:].T, labels, meta)


def _file_stem(name: str) -> str:
    stem = re.sub(r"[^0-9A-Za-z._-]+", "_", name).strip("._")
    return stem or "spectrum"


def write_spectrum_files(
    spectra: Sequence[Spectrum], folder: str | Path, sep: str = "\t", float_format: str = "%.17g"
) -> list[Path]:
    """One two-column text file per spectrum in ``folder`` (names from ``name``, made unique); lossless
    with the default ``%.17g``. Returns the paths in the order of ``spectra``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    used: set[str] = set()
    paths = []
    for i, s in enumerate(spectra):
        stem = _file_stem(str(s.metadata.get("name") or f"spectrum_{i}"))
        if "library_id" in s.metadata:
            stem = f"{s.metadata['library_id']}_{stem}"
        candidate, k = stem, 1
        while candidate in used:
            k += 1
            candidate = f"{stem}_{k}"
        used.add(candidate)
        path = folder / f"{candidate}.txt"
        np.savetxt(path, np.column_stack([s.wavenumbers, s.intensities]), delimiter=sep, fmt=float_format)
        paths.append(path)
    return paths
