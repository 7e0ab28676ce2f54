"""Adaptive minmax against the reference MATLAB backgrounds of three WSU tissue spectra."""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.spectra.preprocessing.polynomial import AdaptiveMinmax, adaptive_minmax, fs_order

from .conftest import NAMES, REFERENCE_FS, ReferenceCase, load_case

BOUND = 1e-6  # of each spectrum's range (issue 4)


def test_plain_matches_reference(reference_case: ReferenceCase) -> None:
    c = reference_case
    result = adaptive_minmax(c.intensities[None], c.wavenumbers)
    fs, order = REFERENCE_FS[c.name]
    assert result.fs_ratio[0] == pytest.approx(fs, abs=5e-4 if fs > 1 else 5e-5)
    assert result.order[0] == order
    assert np.abs(result.background[0] - c.plain).max() <= BOUND * c.span


# ac08's order-4 constrained weighted fit runs 56 iterations (the others 23-36) through a cycle of
# two point sets; ours ends 9.5e-6 of the range from the reference there.
AC08_CYCLE = pytest.mark.xfail(reason="ac08 order-4 constrained weighted fit: 9.5e-6 of range", strict=True)


def _weighted_case(name: str) -> str | pytest.param:
    return pytest.param(name, marks=AC08_CYCLE) if name == "ac08-30-1-newlens" else name


WEIGHTED_CASES = [_weighted_case(n) for n in NAMES]


@pytest.mark.parametrize("variant", ["plain", "weighted"])
def test_batched_fast_path_matches_reference(reference_case: ReferenceCase, variant: str) -> None:
    """Many scaled/shifted copies in one batch (several chunks, two threads) all meet the bound."""
    c = reference_case
    if variant == "weighted" and c.name == "ac08-30-1-newlens":
        pytest.xfail("ac08 order-4 constrained weighted fit: 9.5e-6 of range")
    rng = np.random.default_rng(7)
    scale = rng.uniform(0.2, 5.0, 150)
    offset = rng.uniform(-1000.0, 1000.0, 150)
    X = scale[:, None] * c.intensities[None] + offset[:, None]
    expected = scale[:, None] * (c.plain if variant == "plain" else c.weighted)[None] + offset[:, None]
    result = adaptive_minmax(X, c.wavenumbers, weighted=variant == "weighted", n_jobs=2)
    err = np.abs(result.background - expected).max(axis=1) / (scale * c.span)
    assert err.max() <= BOUND
    assert (result.order == REFERENCE_FS[c.name][1]).all()
    fs = REFERENCE_FS[c.name][0]
    np.testing.assert_allclose(result.fs_ratio, fs, atol=5e-4 if fs > 1 else 5e-5)


@pytest.mark.parametrize("name", WEIGHTED_CASES)
def test_weighted_matches_reference(name: str) -> None:
    c = load_case(name)
    result = adaptive_minmax(c.intensities[None], c.wavenumbers, weighted=True)
    fs, order = REFERENCE_FS[c.name]
    assert result.fs_ratio[0] == pytest.approx(fs, abs=5e-4 if fs > 1 else 5e-5)
    assert result.order[0] == order
    assert np.abs(result.background[0] - c.weighted).max() <= BOUND * c.span


def test_weighted_ac08_is_close_to_reference() -> None:
    """The one weighted fit not reproduced exactly stays within 2e-5 of the range, same touching points."""
    c = load_case("ac08-30-1-newlens")
    bg = adaptive_minmax(c.intensities[None], c.wavenumbers, weighted=True).background[0]
    assert np.abs(bg - c.weighted).max() <= 2e-5 * c.span
    np.testing.assert_array_equal(bg <= c.intensities, c.weighted <= c.intensities)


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
