"""Raman band assignment lookup: which components have a band near a peak (seed §3.5.4.3, §3.5.5 "peak lookup").

The seed associates peaks with chemical compounds "using a peak table like the one in [77]" and lets the
user customise "the table of component peaks ... to fit the desired application". sensorbot ships
``sensorbot/data/bands/raman_bands.csv`` (proteins, lipids, nucleic acids, carbohydrates, carotenoids,
minerals, polymers; every row cites its literature source). A lab replaces it (``path``) or extends it
(``extra_paths``) from config, in the same CSV format::

    # comment lines start with '#'
    position_cm,tolerance_cm,component,category,assignment,reference
    1004,,phenylalanine,protein,symmetric ring breathing,"Movasaghi et al. 2007, ..."

``tolerance_cm`` may be blank (the lookup's tolerance applies). Malformed rows (a position that is not a
number, an empty component or reference, a negative tolerance, a wrong number of columns) are skipped
and reported in :attr:`BandTable.problems` as ``file:line: reason``; they never abort the lookup.
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import numpy as np
import pandas as pd

from sensorbot.registry import ANALYSIS, INPUT_PATH, ConfigError
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.readers.base import resolve_path

log = logging.getLogger(__name__)

DEFAULT_TABLE = Path(__file__).resolve().parents[1] / "data" / "bands" / "raman_bands.csv"
COLUMNS = ("position_cm", "tolerance_cm", "component", "category", "assignment", "reference")
REQUIRED = ("position_cm", "component", "reference")


@dataclass
class BandTable:
    """Band rows (a DataFrame with :data:`COLUMNS`) and the problems met while reading them."""

    bands: pd.DataFrame
    problems: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.bands)

    @classmethod
    def read(cls, paths: Sequence[Path | str]) -> BandTable:
        """Read and concatenate band CSV files; malformed rows are skipped and listed in ``problems``."""
        frames, problems = [], []
        for path in paths:
            rows, bad = read_band_rows(Path(path))
            frames.append(rows)
            problems.extend(bad)
        bands = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=list(COLUMNS))
        if problems:
            log.warning("band table: %d malformed rows skipped: %s", len(problems), "; ".join(problems[:5]))
        bands = bands.sort_values("position_cm", kind="stable").reset_index(drop=True)
        return cls(bands, problems, list(map(str, paths)))

    def lookup(self, positions: Iterable[float], tolerance_cm: float = 8.0) -> pd.DataFrame:
        """Every band within tolerance of each position (cm⁻¹), nearest first.

        A row's own ``tolerance_cm`` (broad bands such as amide I) replaces ``tolerance_cm`` when larger.
        Columns: ``query_cm``, ``position_cm``, ``offset_cm`` (band − query), ``component``,
        ``category``, ``assignment``, ``reference``. Positions without a match have no rows.
        """
        query = np.asarray(list(positions), dtype=float)
        bands = self.bands
        if query.size == 0 or bands.empty:
            return pd.DataFrame(columns=["query_cm", "offset_cm", *COLUMNS])
        band_pos = bands["position_cm"].to_numpy(float)
        own = bands["tolerance_cm"].to_numpy(float)
        tol = np.fmax(np.nan_to_num(own, nan=0.0), tolerance_cm)
        offset = band_pos[None, :] - query[:, None]
        qi, bi = np.nonzero(np.abs(offset) <= tol[None, :])
        out = bands.iloc[bi].reset_index(drop=True)
        out.insert(0, "offset_cm", offset[qi, bi])
        out.insert(0, "query_cm", query[qi])
        out["_abs"] = np.abs(out["offset_cm"])
        return out.sort_values(["query_cm", "_abs"], kind="stable").drop(columns="_abs").reset_index(drop=True)

    def components_near(self, position: float, tolerance_cm: float = 8.0) -> list[str]:
        """Distinct component names with a band near ``position`` (cm⁻¹), nearest first."""
        hits = self.lookup([position], tolerance_cm)
        return list(dict.fromkeys(hits["component"].tolist()))

    def annotate(self, peaks: pd.DataFrame, tolerance_cm: float = 8.0, column: str = "centre_cm") -> pd.DataFrame:
        """``peaks`` with ``components`` (names near each peak, nearest first, ``; ``-joined; empty if none)."""
        hits = self.lookup(peaks[column].to_numpy(float), tolerance_cm) if len(peaks) else None
        names = []
        for position in peaks[column].to_numpy(float) if len(peaks) else []:
            found = hits[hits["query_cm"] == position]["component"].tolist()
            names.append("; ".join(dict.fromkeys(found)))
        return peaks.assign(components=names)


def read_band_rows(path: Path) -> tuple[pd.DataFrame, list[str]]:
    """The valid rows of one band CSV and ``file:line: reason`` for each malformed one."""
    if not path.is_file():
        raise ConfigError(f"band table {str(path)!r} does not exist (expected a CSV with columns {', '.join(COLUMNS)})")
    rows, problems = [], []
    with path.open(newline="", encoding="utf-8") as handle:
        numbered = [(i, line) for i, line in enumerate(handle, start=1) if line.strip() and not line.startswith("#")]
    if not numbered:
        return pd.DataFrame(columns=list(COLUMNS)), [f"{path}: no header and no rows"]
    reader = csv.reader([line for _, line in numbered])
    header = [h.strip() for h in next(reader)]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        return pd.DataFrame(columns=list(COLUMNS)), [
            f"{path}:{numbered[0][0]}: header lacks column(s) {', '.join(missing)} (have {', '.join(header)})"
        ]
    for (line_no, _), values in zip(numbered[1:], reader, strict=True):
        place = f"{path}:{line_no}"
        if len(values) != len(header):
            problems.append(f"{place}: {len(values)} fields, the header has {len(header)}")
            continue
        row = {h: v.strip() for h, v in zip(header, values, strict=True)}
        reason = _row_problem(row)
        if reason:
            problems.append(f"{place}: {reason}")
            continue
        tolerance = row.get("tolerance_cm", "")
        rows.append(
            {
                "position_cm": float(row["position_cm"]),
                "tolerance_cm": float(tolerance) if tolerance else math.nan,
                "component": row["component"],
                "category": row.get("category", ""),
                "assignment": row.get("assignment", ""),
                "reference": row["reference"],
            }
        )
    return pd.DataFrame(rows, columns=list(COLUMNS)), problems


def _row_problem(row: dict[str, str]) -> str | None:
    try:
        position = float(row["position_cm"])
    except ValueError:
        return f"position_cm {row['position_cm']!r} is not a number (cm^-1)"
    if not math.isfinite(position) or position < 0:
        return f"position_cm {position} must be a finite, non-negative Raman shift (cm^-1)"
    tolerance = row.get("tolerance_cm", "")
    if tolerance:
        try:
            tol = float(tolerance)
        except ValueError:
            return f"tolerance_cm {tolerance!r} is not a number (cm^-1)"
        if not math.isfinite(tol) or tol < 0:
            return f"tolerance_cm {tol} must be finite and non-negative (cm^-1)"
    for key in ("component", "reference"):
        if not row[key]:
            return f"empty {key} (every band needs a component and its literature reference)"
    return None


@ANALYSIS.register("band_lookup")
@declared
class BandLookup:
    """Assign components to peak positions from a band table (seed §3.5.5 "peak lookup").

    ``path``: the band CSV (None = the shipped ``raman_bands.csv``), absolute or relative to the repository
    root (else the working directory); ``extra_paths``: more CSVs appended to it (a lab's own bands);
    ``tolerance_cm``: the largest |peak − band| (cm⁻¹) that counts as a match; ``categories``: keep only
    bands of these categories (e.g. ``[protein, lipid, nucleic_acid]`` for tissue; None = all).
    """

    path: Annotated[INPUT_PATH | None, Doc("band table; null: the shipped table")] = None
    extra_paths: list[INPUT_PATH] | None = None
    tolerance_cm: Annotated[float, Ge(0), Unit("cm⁻¹"), Doc("largest peak-to-band distance that matches")] = 8.0
    categories: Annotated[list[str] | None, Doc("band categories kept; null = all")] = None

    def check_relations(self) -> None:
        self._paths()  # a missing file is a config error now, not at the first lookup

    def _paths(self) -> list[Path]:
        main = resolve_path(self.path, "path") if self.path else DEFAULT_TABLE
        return [main, *(resolve_path(p, "extra_paths") for p in self.extra_paths or [])]

    def table(self) -> BandTable:
        """The band table (read once, then cached); a :class:`ConfigError` if it has no valid row."""
        cached = getattr(self, "_table", None)
        if cached is not None:
            return cached
        paths = self._paths()
        table = BandTable.read(paths)
        if len(table) == 0:
            raise ConfigError(
                f"band_lookup: no valid band rows in {', '.join(map(str, paths))}; problems: "
                f"{'; '.join(table.problems[:5]) or 'none'}"
            )
        if self.categories is not None:
            known = set(table.bands["category"])
            unknown = sorted(set(self.categories) - known)
            if unknown:
                raise ConfigError(
                    f"band_lookup.categories: {unknown} are not categories of the band table; it has "
                    f"{', '.join(sorted(known))}"
                )
            table.bands = table.bands[table.bands["category"].isin(self.categories)].reset_index(drop=True)
        self._table = table
        return table

    def lookup(self, positions: Iterable[float], table: BandTable | None = None) -> pd.DataFrame:
        return (table or self.table()).lookup(positions, self.tolerance_cm)
