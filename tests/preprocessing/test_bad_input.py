"""Bad input: clear errors or documented handling, never silent garbage."""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.registry import PREPROCESS, ConfigError, build
from sensorbot.spectra.preprocessing import Pipeline

AXIS = np.linspace(600.0, 1800.0, 600)


def spectra(n: int = 3) -> np.ndarray:
    rng = np.random.default_rng(0)
    return 1000 + 300 * np.exp(-0.5 * ((AXIS - 1000) / 20) ** 2) + rng.normal(0, 5, (n, AXIS.size))


@pytest.mark.parametrize("name", ["median_filter", "wavelet_denoise", "adaptive_minmax", "normalize_minmax"])
def test_nan_and_inf_rows_fail_by_index(name: str) -> None:
    X = spectra(4)
    X[1, 5] = np.nan
    X[3, :] = np.inf
    step = build(PREPROCESS, name)
    out, _ = step.transform(X, AXIS)
    assert sorted(step.failures_) == [1, 3]
    assert np.isnan(out[[1, 3]]).all() and np.isfinite(out[[0, 2]]).all()


@pytest.mark.parametrize(
    "name", ["adaptive_minmax", "normalize_minmax", "normalize_vector", "snv", "rolling_circle", "morphological_2d"]
)
def test_constant_spectra_fail_clearly(name: str) -> None:
    X = np.vstack([spectra(1), np.zeros((1, AXIS.size)) + (0.0 if name == "normalize_vector" else 5.0)])
    step = build(PREPROCESS, name)
    out, _ = step.transform(X, AXIS)
    assert list(step.failures_) == [1] and np.isnan(out[1]).all() and np.isfinite(out[0]).all()


@pytest.mark.parametrize(
    ("cfg", "points"),
    [
        ({"name": "median_filter", "window": 11}, 9),
        ({"name": "wavelet_denoise"}, 400),
        ({"name": "adaptive_minmax"}, 7),
        ({"name": "modpoly", "order": 6}, 7),
    ],
)
def test_spectra_shorter_than_the_window_or_order_are_refused(cfg: dict, points: int) -> None:
    step = build(PREPROCESS, cfg)
    with pytest.raises(ValueError, match=f"spectra have {points} points, but the step needs at least"):
        step.transform(np.ones((2, points)), np.arange(float(points)))


def test_unsorted_or_mismatched_axes_are_refused() -> None:
    step = build(PREPROCESS, "median_filter")
    with pytest.raises(ValueError, match="strictly ascending"):
        step.transform(spectra(), AXIS[::-1])
    with pytest.raises(ValueError, match="wavenumbers for spectra of"):
        step.transform(spectra(), AXIS[:-1])
    with pytest.raises(ValueError, match="2-D batch"):
        step.transform(spectra()[0], AXIS)
    bad = AXIS.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        step.transform(spectra(), bad)


def test_artifact_on_another_axis_is_refused_or_resampled_explicitly() -> None:
    other = np.linspace(500.0, 1900.0, 800)
    peak = np.exp(-0.5 * ((other - 1000) / 20) ** 2)
    cfg = {"name": "artifact_removal", "artifact_wavenumbers": other.tolist(), "artifact_intensities": peak.tolist()}
    with pytest.raises(ValueError, match="another axis.*resample: true"):
        build(PREPROCESS, cfg).transform(spectra(), AXIS)
    step = build(PREPROCESS, {**cfg, "resample": True})
    step.transform(spectra(), AXIS)
    assert step.scale_.shape == (3,) and (step.scale_ > 250).all()
    short = {**cfg, "artifact_wavenumbers": other[100:].tolist(), "artifact_intensities": peak[100:].tolist()}
    with pytest.raises(ValueError, match="does not cover"):
        build(PREPROCESS, {**short, "resample": True}).transform(spectra(), AXIS)
    with pytest.raises(ConfigError, match="either as 'path'"):
        build(PREPROCESS, {"name": "artifact_removal"})


def test_region_and_band_outside_the_axis_are_refused() -> None:
    with pytest.raises(ValueError, match="lie in"):
        build(PREPROCESS, {"name": "region_background", "start": 100, "stop": 200}).transform(spectra(), AXIS)
    with pytest.raises(ValueError, match="reference band"):
        build(PREPROCESS, {"name": "normalize_band", "start": 100, "stop": 200}).transform(spectra(), AXIS)
    with pytest.raises(ConfigError, match="must be greater"):
        Pipeline.from_config([{"name": "crop", "start": 900, "stop": 800}])
    with pytest.raises(ConfigError, match=r"bands: \[1200, 1100\]: stop must be greater than start"):
        Pipeline.from_config([{"name": "exclude", "bands": [[1200, 1100]]}])
    with pytest.raises(ConfigError, match=r"preprocess.*bands.*list\[tuple\[float, float\]\]"):
        Pipeline.from_config([{"name": "exclude", "bands": [[1200]]}])


def test_artifact_from_a_file(tmp_path) -> None:  # noqa: ANN001 - pytest fixture
    peak = 100 * np.exp(-0.5 * ((AXIS - 1200) / 6) ** 2)
    path = tmp_path / "lens.txt"
    np.savetxt(path, np.column_stack([AXIS[::-1], peak[::-1]]), delimiter="\t")  # descending, as exported
    step = build(PREPROCESS, {"name": "artifact_removal", "path": str(path), "poly_order": 1})
    sloped = 1000 + 0.3 * AXIS + np.random.default_rng(2).normal(0, 1, (3, AXIS.size))
    step.transform(sloped + 0.5 * peak, AXIS)
    assert step.scale_ == pytest.approx(np.full(3, 0.5), rel=0.01)
    with pytest.raises(ValueError, match="does not exist"):
        build(PREPROCESS, {"name": "artifact_removal", "path": str(tmp_path / "none.txt")}).transform(spectra(), AXIS)
