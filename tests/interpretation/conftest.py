"""Synthetic spectra with known Gaussian–Lorentzian peaks, shared by the interpretation tests."""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.peak_characterization import gaussian_lorentzian

AXIS = np.arange(400.0, 1800.0, 2.0)
BASE_PEAKS = [(1.0, 1004.0, 6.0, 0.5), (0.7, 1450.0, 12.0, 0.4), (0.9, 1655.0, 15.0, 0.6)]
BAND = (0.35, 1240.0, 8.0, 0.5)  # only group B has it


def group_pair(n: int = 12, noise: float = 0.01, seed: int = 0, extra_group: bool = False) -> SpectralSet:
    """Groups A and B sharing three peaks; B also has a band at 1240 cm^-1 (C, if asked, a band at 800)."""
    rng = np.random.default_rng(seed)
    base = sum(gaussian_lorentzian(AXIS, *p) for p in BASE_PEAKS)
    groups = [("A", base), ("B", base + gaussian_lorentzian(AXIS, *BAND))]
    if extra_group:
        groups.append(("C", base + gaussian_lorentzian(AXIS, 0.5, 800.0, 10.0, 0.5)))
    X = np.vstack([mean + noise * rng.standard_normal((n, AXIS.size)) for _, mean in groups])
    labels = np.repeat([g for g, _ in groups], n)
    return SpectralSet(AXIS.copy(), X, labels)


@pytest.fixture
def pair() -> SpectralSet:
    return group_pair()
