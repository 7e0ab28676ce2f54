"""Discriminating regions (seed §3.5.4.3): PLS on a synthetic pair that differs in one known band."""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.registry import ANALYSIS, ConfigError, build
from sensorbot.spectra.discriminating_regions import contiguous_runs, significant_peaks
from sensorbot.spectra.peak_characterization import PeakCharacterization

from .conftest import AXIS, BAND, group_pair


def regions_of(data, **params):
    return build(ANALYSIS, {"name": "discriminating_regions", **params}).analyse(data)


@pytest.mark.parametrize("n_components", [1, 2, 4])
def test_regions_contain_the_band_and_nothing_else(pair, n_components: int) -> None:
    result = regions_of(pair, n_components=n_components)
    centre, width = BAND[1], BAND[2]
    assert len(result.regions) == 1, result.regions
    region = result.regions.iloc[0]
    assert region["start_cm"] <= centre <= region["end_cm"]
    assert region["end_cm"] - region["start_cm"] <= 4 * width
    assert region["favours"] == "B"
    above = np.abs(result.coefficients) >= result.threshold
    assert np.all(np.abs(AXIS[above] - centre) <= 2 * width)
    assert result.counts == (12, 12)


def test_one_component_pls_matches_the_covariance_formula(pair) -> None:
    """Independent oracle: PLS1 with one latent variable has w ∝ Xᶜᵀyᶜ and b = w (tᵀy / tᵀt)."""
    result = regions_of(pair, n_components=1)
    X = pair.intensities - pair.intensities.mean(axis=0)
    y = (pair.labels == "B").astype(float)
    y = y - y.mean()
    w = X.T @ y
    w /= np.linalg.norm(w)
    t = X @ w
    np.testing.assert_allclose(result.coefficients, w * (t @ y) / (t @ t), rtol=1e-8, atol=1e-12)


def test_absolute_threshold_and_min_width(pair) -> None:
    strict = regions_of(pair, threshold=1e9, threshold_mode="absolute")
    assert strict.regions.empty and any("threshold" in n for n in strict.notes)
    loose = regions_of(pair, threshold=0.05, threshold_mode="relative")
    assert len(loose.regions) >= 1
    wide_only = regions_of(pair, threshold=0.05, min_width_cm=10.0)
    assert (wide_only.regions["width_cm"] >= 10.0).all()
    assert wide_only.mask.sum() <= loose.mask.sum()


def test_group_mapping_merges_labels() -> None:
    data = group_pair(extra_group=True)
    result = regions_of(data, groups={"plain": ["A"], "banded": ["B", "C"]})
    assert result.groups == ("plain", "banded")
    assert result.counts == (12, 24)
    assert result.contains(1240.0)
    assert result.contains(800.0, tolerance_cm=4.0)


def test_single_or_too_many_groups_are_explained() -> None:
    data = group_pair(extra_group=True)
    with pytest.raises(ConfigError, match="exactly two groups.*3 label"):
        regions_of(data)
    single = data.subset(data.labels == "A")
    with pytest.raises(ConfigError, match="exactly two groups.*1 label"):
        regions_of(single)
    with pytest.raises(ConfigError, match="has no spectra"):
        regions_of(data, groups={"a": ["A"], "z": ["Z"]})
    with pytest.raises(ConfigError, match="in both groups"):
        regions_of(data, groups={"a": ["A", "B"], "b": ["B"]})
    with pytest.raises(ConfigError, match="exactly two groups"):
        regions_of(data, groups={"a": ["A"], "b": ["B"], "c": ["C"]})
    with pytest.raises(ConfigError, match="threshold"):
        build(ANALYSIS, {"name": "discriminating_regions", "threshold": 2.0})


def test_identical_groups_give_no_regions_without_crashing() -> None:
    data = group_pair(noise=0.0)
    same = data.subset(data.labels == "A")
    same.labels = np.array(["A"] * 6 + ["B"] * 6)
    result = regions_of(same)
    assert result.regions.empty
    assert result.notes


def test_significant_peaks_names_the_band(pair) -> None:
    result = regions_of(pair)
    lookup = build(ANALYSIS, {"name": "band_lookup", "tolerance_cm": 8.0})
    table, characterized = significant_peaks(result, PeakCharacterization(min_height_fraction=0.05), lookup)
    assert {s.name for s in characterized.spectra} == {"A", "B"}
    assert set(table["spectrum"]) == {"B"}  # only B has a peak in the region
    row = table.iloc[0]
    assert abs(row["centre_cm"] - 1240.0) <= 2.0
    assert "amide III (collagen, beta sheet)" in row["components"]


def test_contiguous_runs() -> None:
    mask = np.array([0, 1, 1, 0, 1, 0, 0, 1], dtype=bool)
    assert contiguous_runs(mask) == [(1, 2), (4, 4), (7, 7)]
    assert contiguous_runs(np.zeros(3, dtype=bool)) == []
