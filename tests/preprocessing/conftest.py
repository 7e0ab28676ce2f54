"""Fixtures: the WSU adaptive-minmax reference spectra and backgrounds (``../shared/data``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
REFERENCE = REPO.parent / "shared" / "data" / "adaptive_minmax_reference"
NAMES = ("ac08-30-1-newlens", "mg-1", "sc06-2492-D-1")
# FS ratio and order printed by the reference MATLAB run (../shared/data/README.md).
REFERENCE_FS = {"ac08-30-1-newlens": (2.416, 3), "mg-1": (2.922, 3), "sc06-2492-D-1": (0.2251, 2)}


@dataclass(frozen=True)
class ReferenceCase:
    name: str
    wavenumbers: np.ndarray
    intensities: np.ndarray
    plain: np.ndarray
    weighted: np.ndarray

    @property
    def span(self) -> float:
        return float(np.ptp(self.intensities))


def load_case(name: str) -> ReferenceCase:
    if not REFERENCE.is_dir():
        pytest.skip(f"shared reference data not found at {REFERENCE}")
    table = np.loadtxt(REFERENCE / f"background_{name}.txt")
    raw = np.loadtxt(REFERENCE / f"{name}.txt")
    raw = raw[np.argsort(raw[:, 0])]
    # The input file (sorted) and the reference table's first two columns must agree.
    np.testing.assert_array_equal(raw, table[:, :2])
    return ReferenceCase(name, table[:, 0], table[:, 1], table[:, 2], table[:, 3])


@pytest.fixture(scope="session", params=NAMES)
def reference_case(request: pytest.FixtureRequest) -> ReferenceCase:
    return load_case(request.param)


@pytest.fixture(scope="session")
def reference_cases() -> list[ReferenceCase]:
    return [load_case(n) for n in NAMES]
