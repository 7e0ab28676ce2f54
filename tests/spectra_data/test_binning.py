"""resample(): bin-averaging against scipy.stats.binned_statistic, interpolation against numpy.interp,
coverage refuse/crop reported by index, no extrapolation (seed §3.5.4)."""

import numpy as np
import pytest
from scipy.stats import binned_statistic

from sensorbot.spectra.binning import common_axis, resample


def _ragged(rng, n=6):
    ws, ys = [], []
    for _ in range(n):
        w = np.sort(rng.uniform(90, 2110, size=int(rng.integers(700, 1400))))
        ws.append(np.unique(w))
        ys.append(rng.normal(size=ws[-1].size).cumsum())
    return ws, ys


def test_bin_mode_matches_binned_statistic_on_ragged_axes():
    rng = np.random.default_rng(1)
    ws, ys = _ragged(rng)
    axis, X, report = resample(ws, ys, 100, 2100, 5.0, mode="bin")
    assert axis[0] == 100 and axis[-1] == 2100 and np.allclose(np.diff(axis), 5.0)
    edges = np.concatenate([axis - 2.5, [axis[-1] + 2.5]])
    n_empty = 0
    for i, (w, y) in enumerate(zip(ws, ys, strict=True)):
        expected, _, _ = binned_statistic(w, y, statistic="mean", bins=edges)
        empty = np.isnan(expected)  # random axes leave a few bins without samples
        expected[empty] = np.interp(axis[empty], w, y)
        np.testing.assert_allclose(X[i], expected, rtol=1e-12, atol=1e-12)
        n_empty += int(empty.sum())
    assert report.refused == [] and report.empty_bins == n_empty > 0


def test_interpolate_mode_matches_numpy_interp_shared_axis():
    rng = np.random.default_rng(2)
    w = np.linspace(400, 1790, 696)
    Y = rng.normal(size=(20, w.size))
    axis, X, _ = resample(w, Y, 410.5, 1780, 3.3, mode="interpolate")
    expected = np.vstack([np.interp(axis, w, y) for y in Y])
    np.testing.assert_allclose(X, expected, rtol=1e-12, atol=1e-12)


def test_empty_bins_are_interpolated_not_left_nan():
    w = np.arange(0.0, 101.0, 10.0)  # coarser than the 2 cm^-1 step
    y = w**2
    axis, X, report = resample(w, y, 0, 100, 2.0, mode="bin")
    assert np.isfinite(X).all()
    assert report.empty_bins == (axis.size - w.size)
    np.testing.assert_allclose(X[0], np.interp(axis, w, y))


def test_refuse_lists_spectra_that_do_not_cover_and_never_extrapolates():
    w_full = np.linspace(100, 2000, 500)
    w_short = np.linspace(300, 2000, 400)
    ws = [w_full, w_short, w_full]
    ys = [np.ones(500), np.ones(400), 2 * np.ones(500)]
    axis, X, report = resample(ws, ys, 150, 1950, 10, mode="interpolate", coverage="refuse")
    assert report.refused == [1] and "300" in report.reasons[1]
    assert report.kept.tolist() == [0, 2]
    np.testing.assert_allclose(X, [[1.0] * axis.size, [2.0] * axis.size])


def test_crop_shrinks_axis_to_common_coverage_and_reports_culprits():
    ws = [np.linspace(100, 2000, 500), np.linspace(302, 1803, 400)]
    ys = [np.linspace(0, 1, 500), np.linspace(0, 1, 400)]
    axis, X, report = resample(ws, ys, 150, 1950, 10, mode="interpolate", coverage="crop")
    assert report.cropped == [1] and report.refused == []
    assert axis[0] == 310 and axis[-1] == 1800  # on the requested grid, inside [302, 1803]
    assert axis[0] >= ws[1][0] and axis[-1] <= ws[1][-1]
    assert X.shape == (2, axis.size)


def test_bad_arguments_are_errors():
    w = np.linspace(0, 10, 11)
    with pytest.raises(ValueError, match="mode"):
        resample(w, np.ones(11), 0, 10, 1, mode="spline")
    with pytest.raises(ValueError, match="coverage"):
        resample(w, np.ones(11), 0, 10, 1, coverage="extrapolate")
    with pytest.raises(ValueError, match="NaN"):
        resample(w, np.r_[np.ones(10), np.nan], 0, 10, 1)
    with pytest.raises(ValueError, match="no spectrum covers"):
        resample(w, np.ones(11), -5, 10, 1)
    with pytest.raises(ValueError, match="step"):
        common_axis(0, 10, 0)
    with pytest.raises(ValueError, match="ascending"):
        resample([w[::-1]], [np.ones(11)], 0, 10, 1)
