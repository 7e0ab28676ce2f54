"""Adaptive minmax against the reference MATLAB backgrounds of three WSU tissue spectra."""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.spectra.preprocessing.polynomial import AdaptiveMinmax, adaptive_minmax, fs_order, minmax_fits

from .conftest import NAMES, REFERENCE_FS, ReferenceCase, load_case

BOUND = 1e-6  # of each spectrum's range (issue 4)
CASES = [(name, variant) for variant in ("plain", "weighted") for name in NAMES]


def _assert_fs_and_order(name: str, fs_ratio: np.ndarray, order: np.ndarray) -> None:
    fs, expected = REFERENCE_FS[name]
    np.testing.assert_allclose(fs_ratio, fs, atol=5e-4 if fs > 1 else 5e-5)
    assert (order == expected).all()


@pytest.mark.parametrize(("name", "variant"), CASES)
def test_matches_reference(name: str, variant: str) -> None:
    c = load_case(name)
    result = adaptive_minmax(c.intensities[None], c.wavenumbers, weighted=variant == "weighted")
    _assert_fs_and_order(name, result.fs_ratio, result.order)
    expected = c.plain if variant == "plain" else c.weighted
    assert np.abs(result.background[0] - expected).max() <= BOUND * c.span


@pytest.mark.parametrize(("name", "variant"), CASES)
def test_batched_fast_path_matches_reference(name: str, variant: str) -> None:
    """Many scaled/shifted copies in one batch (several chunks, two threads) all meet the bound."""
    c = load_case(name)
    rng = np.random.default_rng(7)
    scale = rng.uniform(0.2, 5.0, 150)
    offset = rng.uniform(-1000.0, 1000.0, 150)
    X = scale[:, None] * c.intensities[None] + offset[:, None]
    expected = scale[:, None] * (c.plain if variant == "plain" else c.weighted)[None] + offset[:, None]
    result = adaptive_minmax(X, c.wavenumbers, weighted=variant == "weighted", n_jobs=2)
    err = np.abs(result.background - expected).max(axis=1) / (scale * c.span)
    assert err.max() <= BOUND
    _assert_fs_and_order(name, result.fs_ratio, result.order)


def _weighted_fit_by_repetition(y: np.ndarray, x: np.ndarray, order: int, constrained: bool) -> tuple[np.ndarray, int]:
    """The weighted schedule written literally: the points above the last fit appended round(f·p) times,
    at least round(0.1·p) times after the 50th fit. Returns the last fit and the number of fits."""
    p = y.size
    w, above, frac = y.copy(), None, 0.03
    for n_fits in range(1, 201):
        if constrained:
            w[0], w[-1] = y[0], y[-1]
        applied = max(frac, 0.1) if n_fits > 50 else frac
        rows = np.arange(p) if above is None else np.r_[np.arange(p), np.repeat(above, int(applied * p + 0.5))]
        f = np.polynomial.Polynomial.fit(x[rows], w[rows], order)(x)
        new = np.flatnonzero(f > y)
        same = above is not None and np.array_equal(new, above)
        if same and frac > 0.5:
            break
        frac = 2 * frac if same else 0.03
        above, w = new, np.minimum(y, f)
    return f, n_fits


@pytest.mark.parametrize(("case", "order", "constrained"), [(2, 2, False), (2, 3, True), (0, 4, True)])
def test_weighted_fits_equal_literal_repetition(
    reference_cases: list[ReferenceCase], case: int, order: int, constrained: bool
) -> None:
    """The batched weighted kernel equals least squares on literally repeated points (independent path).

    ac08's order-4 constrained fit is the reference fit that runs past 50 fits (the raised weights)."""
    c = reference_cases[case]
    fits, iterations = minmax_fits(c.intensities[None], c.wavenumbers, order, constrained, weighted=True)
    expected, n_fits = _weighted_fit_by_repetition(c.intensities, c.wavenumbers, order, constrained)
    assert iterations[0] == n_fits
    assert np.abs(fits[0] - expected).max() <= 1e-9 * c.span


def test_weighted_batch_equals_per_spectrum(reference_cases: list[ReferenceCase]) -> None:
    c = reference_cases[1]
    X = np.vstack(
        [c.intensities * s for s in (1.0, 0.5, 3.0)]
        + [np.interp(c.wavenumbers, r.wavenumbers, r.intensities) for r in reference_cases]
    )
    batch = adaptive_minmax(X, c.wavenumbers, weighted=True, n_jobs=2).background
    for i in range(X.shape[0]):
        one = adaptive_minmax(X[i : i + 1], c.wavenumbers, weighted=True).background[0]
        np.testing.assert_allclose(batch[i], one, rtol=1e-9, atol=1e-9 * np.ptp(X[i]))


def test_step_subtracts_and_exposes_fit(reference_cases: list[ReferenceCase]) -> None:
    c = reference_cases[0]
    X = np.vstack([c.intensities, np.full_like(c.intensities, 3.0), 2 * c.intensities])
    step = AdaptiveMinmax()
    out, axis = step.fit_transform(X, c.wavenumbers)
    np.testing.assert_array_equal(axis, c.wavenumbers)
    np.testing.assert_allclose(out[0], np.maximum(c.intensities - c.plain, 0), atol=1e-6 * c.span)
    assert np.isnan(out[1]).all() and "constant" in step.failures_[1]
    assert step.order_.tolist() == [3, 0, 3]
    assert np.isnan(step.fs_ratio_[1]) and step.fs_ratio_[2] == pytest.approx(step.fs_ratio_[0])
    np.testing.assert_allclose(step.background_[2], 2 * step.background_[0], rtol=1e-9)
    scaled, _ = AdaptiveMinmax(scale_to_unit=True).transform(X[:1], c.wavenumbers)
    assert scaled.min() == 0.0 and scaled.max() == pytest.approx(1.0)


def test_order_thresholds_follow_the_reference_table() -> None:
    fs = np.array([0.0, 0.19, 0.2, 0.74, 0.75, 8.4, 8.5, 54.9, 55, 239, 240, 1e9, np.inf])
    assert fs_order(fs, (0.2, 0.75, 8.5, 55.0, 240.0), (1, 2, 3, 4, 5, 6)).tolist() == [
        1,
        1,
        2,
        2,
        3,
        3,
        4,
        4,
        5,
        5,
        6,
        6,
        6,
    ]


def test_polynomial_spectrum_gets_infinite_fs(reference_cases: list[ReferenceCase]) -> None:
    """A spectrum that is itself a low-order polynomial leaves no signal: FS = inf, highest order."""
    t = np.linspace(-1, 1, 500)
    y = 3 + 2 * t - t**2
    result = adaptive_minmax(y[None], np.linspace(500, 1800, 500))
    assert np.isinf(result.fs_ratio[0]) and result.order[0] == 6
    np.testing.assert_allclose(result.background[0], y, atol=1e-9)


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="one entry more"):
        AdaptiveMinmax(orders=[1, 2])
    with pytest.raises(ValueError, match="ascending"):
        AdaptiveMinmax(fs_thresholds=[1.0, 0.5, 2, 3, 4])
    with pytest.raises(ValueError, match="at least"):
        AdaptiveMinmax().transform(np.ones((1, 5)) * np.arange(5), np.arange(5.0))


def test_region_background_redoes_the_subtraction_inside_the_range(reference_cases: list[ReferenceCase]) -> None:
    from sensorbot.registry import PREPROCESS, build

    c = reference_cases[2]
    first, _ = AdaptiveMinmax().transform(c.intensities[None], c.wavenumbers)
    step = build(PREPROCESS, {"name": "region_background", "start": 1200.0, "stop": 1500.0})
    out, _ = step.transform(first, c.wavenumbers)
    inside = (c.wavenumbers >= 1200.0) & (c.wavenumbers <= 1500.0)
    np.testing.assert_array_equal(out[0, ~inside], first[0, ~inside])
    region = adaptive_minmax(first[:, inside], c.wavenumbers[inside])
    np.testing.assert_allclose(out[0, inside], np.maximum(first[0, inside] - region.background[0], 0))
    assert np.isnan(step.background_[0, ~inside]).all() and step.order_[0] == region.order[0]
