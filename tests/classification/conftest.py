"""Synthetic spectra for the classification tests: smooth bands, three overlapping groups."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sensorbot.spectra.model import SpectralSet


def synthetic_spectra(
    sizes: tuple[int, ...] = (10, 11, 12), p: int = 300, seed: int = 0, n_groups: int = 5, spread: float = 1.2
) -> SpectralSet:
    """Groups of 'spectra' built from 12 Gaussian bands with class-dependent mean weights.

    ``spread`` (per-spectrum weight noise) makes the classes overlap so that classifiers err on
    some spectra; metadata ``group`` assigns spectra to ``n_groups`` patients at random.
    """
    rng = np.random.default_rng(seed)
    axis = np.linspace(400.0, 1800.0, p)
    centres = rng.uniform(450, 1750, 12)
    bands = np.exp(-(((axis[None, :] - centres[:, None]) / 12.0) ** 2))
    names = np.array([chr(ord("A") + i) for i in range(len(sizes))])
    labels = np.repeat(names, sizes)
    class_mean = rng.normal(0, 1, (len(sizes), 12))
    weights = class_mean[np.searchsorted(names, labels)] + rng.normal(0, spread, (labels.size, 12))
    X = weights @ bands + 3.0 + rng.normal(0, 0.05, (labels.size, p))
    groups = rng.integers(0, n_groups, labels.size).astype(str)
    meta = pd.DataFrame({"group": [f"g{g}" for g in groups], "name": [f"s{i}" for i in range(labels.size)]})
    return SpectralSet(axis, X, labels, meta)


@pytest.fixture
def spectra() -> SpectralSet:
    return synthetic_spectra()
