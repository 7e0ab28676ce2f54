"""Each step against an independent computation, and batch == per-spectrum for every registered step."""

from __future__ import annotations

import numpy as np
import pytest
import pywt
from scipy import ndimage, signal
from scipy.optimize import nnls

from sensorbot.registry import PREPROCESS, build
from sensorbot.spectra.preprocessing.morphological import Morphological2D, RollingCircle, _closed_floor
from sensorbot.spectra.preprocessing.standard_baselines import STEPS

from .conftest import ReferenceCase

# One config per registered step for the batch == per-spectrum check (every step must be listed).
STEP_CONFIGS = {
    "median_filter": {"window": 5},
    "spike_removal": {},
    "wavelet_denoise": {},
    "adaptive_minmax": {},
    "region_background": {"start": 1200.0, "stop": 1500.0},
    "modpoly": {"order": 3},
    "imodpoly": {"order": 3},
    "rolling_circle": {"radius": 60.0},
    "morphological_2d": {"radius": 30},
    "normalize_minmax": {},
    "normalize_vector": {},
    "normalize_area": {},
    "snv": {},
    "normalize_band": {"start": 1400.0, "stop": 1500.0},
    "crop": {"start": 700.0, "stop": 1700.0},
    "exclude": {"bands": [[700.0, 800.0], [1100.0, 1170.0]]},
    "bin": {"start": 700.0, "stop": 1700.0, "step": 2.0},
    "savgol": {"window": 11, "polyorder": 3, "deriv": 1},
    "emsc": {"poly_order": 3},
    "passthrough": {},
}


@pytest.fixture(scope="module")
def batch(reference_cases: list[ReferenceCase]) -> tuple[np.ndarray, np.ndarray]:
    """Real spectra on one axis: the two inVia spectra interpolated onto the first one's axis, scaled copies."""
    axis = reference_cases[0].wavenumbers
    rows = [np.interp(axis, c.wavenumbers, c.intensities) for c in reference_cases]
    rng = np.random.default_rng(3)
    X = np.vstack(rows + [r * rng.uniform(0.3, 3) + rng.normal(0, 30, axis.size) for r in rows for _ in range(3)])
    return X, axis


def artifact_config(axis: np.ndarray) -> dict:
    peak = 50.0 * np.exp(-0.5 * ((axis - 750.0) / 4.0) ** 2) + 20.0 * np.exp(-0.5 * ((axis - 645.0) / 5.0) ** 2)
    return {"artifact_wavenumbers": axis.tolist(), "artifact_intensities": peak.tolist()}


def test_every_registered_step_has_a_batch_check() -> None:
    """Every built-in step (plugins from entry points aside) is listed above.

    The generated pybaselines steps have their own check (test_standard_baselines.py: each row equals the
    library's call on that spectrum alone), and so has spectral_unmixing (test_spectral_unmixing.py: each
    row's abundances equal scipy's nnls on that spectrum alone).
    """
    ours = {n for n in PREPROCESS.names() if PREPROCESS.get(n).__module__.startswith("sensorbot.spectra.preprocessing")}
    assert ours == set(STEP_CONFIGS) | {"artifact_removal", "spectral_unmixing"} | set(STEPS)


@pytest.mark.parametrize("name", [*sorted(STEP_CONFIGS), "artifact_removal"])
def test_batch_equals_per_spectrum(name: str, batch: tuple[np.ndarray, np.ndarray]) -> None:
    X, axis = batch
    cfg = artifact_config(axis) if name == "artifact_removal" else STEP_CONFIGS[name]
    step = build(PREPROCESS, {"name": name, **cfg})
    out, new_axis = step.fit_transform(X, axis)
    assert out.shape == (X.shape[0], new_axis.size) and np.isfinite(out).all()
    for i in range(X.shape[0]):
        one, one_axis = step.transform(X[i : i + 1], axis)
        np.testing.assert_array_equal(one_axis, new_axis)
        np.testing.assert_allclose(one[0], out[i], rtol=1e-9, atol=1e-9 * np.abs(out[i]).max())


def test_median_equals_scipy_medfilt(batch: tuple[np.ndarray, np.ndarray]) -> None:
    X, axis = batch
    out, _ = build(PREPROCESS, {"name": "median_filter", "window": 7}).transform(X, axis)
    for i in range(X.shape[0]):
        np.testing.assert_array_equal(out[i], signal.medfilt(X[i], 7))


def test_wavelet_equals_direct_pywavelets(batch: tuple[np.ndarray, np.ndarray]) -> None:
    """wden(y, 'sqtwolog', 's', 'sln', 5, 'sym8') written out per spectrum with PyWavelets."""
    X, axis = batch
    out, _ = build(PREPROCESS, {"name": "wavelet_denoise"}).transform(X, axis)
    for i in range(X.shape[0]):
        coeffs = pywt.wavedec(X[i], "sym8", mode="symmetric", level=5)
        sigma = np.median(np.abs(coeffs[-1])) / 0.6745
        thr = sigma * np.sqrt(2 * np.log(X.shape[1]))
        shrunk = [coeffs[0]] + [pywt.threshold(d, thr, mode="soft") for d in coeffs[1:]]
        expected = pywt.waverec(shrunk, "sym8", mode="symmetric")[: X.shape[1]]
        np.testing.assert_allclose(out[i], expected, rtol=1e-12, atol=1e-9)


def test_wavelet_level_dependent_hard_and_sure_rules(batch: tuple[np.ndarray, np.ndarray]) -> None:
    X, axis = batch
    y = X[0]
    step = build(
        PREPROCESS,
        {"name": "wavelet_denoise", "noise_scale": "level_dependent", "mode": "hard", "threshold_rule": "minimax"},
    )
    out, _ = step.transform(X[:1], axis)
    coeffs = pywt.wavedec(y, "sym8", mode="symmetric", level=5)
    n = y.size
    shrunk = [coeffs[0]]
    for d in coeffs[1:]:
        sigma = np.median(np.abs(d)) / 0.6745
        shrunk.append(pywt.threshold(d, sigma * (0.3936 + 0.1829 * np.log2(n)), mode="hard"))
    np.testing.assert_allclose(out[0], pywt.waverec(shrunk, "sym8", mode="symmetric")[:n], atol=1e-9)
    # SURE threshold: brute-force the risk over candidate thresholds for one level (thselect 'rigrsure').
    from sensorbot.spectra.preprocessing.wavelet_denoise import _sure_threshold

    d = np.random.default_rng(0).normal(size=200) + np.r_[np.zeros(190), np.full(10, 6.0)]
    cands = np.sort(np.abs(d))
    risk = [d.size - 2 * np.sum(np.abs(d) <= t) + np.sum(np.minimum(d**2, t**2)) for t in cands]
    assert _sure_threshold(d[None])[0] == pytest.approx(cands[int(np.argmin(risk))])


@pytest.mark.parametrize("improved", [False, True])
@pytest.mark.parametrize("order", [2, 5])
def test_modpoly_and_imodpoly_equal_pybaselines(
    reference_cases: list[ReferenceCase], improved: bool, order: int
) -> None:
    pybaselines = pytest.importorskip("pybaselines")
    for c in reference_cases:
        fitter = pybaselines.Baseline(c.wavenumbers)
        method = fitter.imodpoly if improved else fitter.modpoly
        expected, _ = method(c.intensities, poly_order=order, tol=1e-3, max_iter=250)
        name = "imodpoly" if improved else "modpoly"
        step = build(PREPROCESS, {"name": name, "order": order, "clip_negative": False})
        out, _ = step.transform(c.intensities[None], c.wavenumbers)
        np.testing.assert_allclose(step.background_[0], expected, rtol=1e-6)
        np.testing.assert_allclose(out[0], c.intensities - expected, atol=1e-6 * np.abs(expected).max())


def test_modpoly_with_masked_peaks_equals_pybaselines(reference_cases: list[ReferenceCase]) -> None:
    pybaselines = pytest.importorskip("pybaselines")
    c = reference_cases[2]
    expected, _ = pybaselines.Baseline(c.wavenumbers).modpoly(
        c.intensities, poly_order=4, mask_initial_peaks=True, use_original=True
    )
    step = build(PREPROCESS, {"name": "modpoly", "order": 4, "mask_initial_peaks": True, "use_original": True})
    step.transform(c.intensities[None], c.wavenumbers)
    np.testing.assert_allclose(step.background_[0], expected, rtol=1e-6)


def test_normalisations() -> None:
    axis = np.linspace(400.0, 1800.0, 200)
    rng = np.random.default_rng(1)
    X = rng.uniform(1.0, 5.0, (4, 200))
    mm, _ = build(PREPROCESS, "normalize_minmax").transform(X, axis)
    assert np.allclose(mm.min(axis=1), 0) and np.allclose(mm.max(axis=1), 1)
    np.testing.assert_allclose(mm[0], (X[0] - X[0].min()) / np.ptp(X[0]))
    vec, _ = build(PREPROCESS, "normalize_vector").transform(X, axis)
    np.testing.assert_allclose(np.linalg.norm(vec, axis=1), 1)
    area, _ = build(PREPROCESS, "normalize_area").transform(X, axis)
    np.testing.assert_allclose([np.sum((a[1:] + a[:-1]) / 2 * np.diff(axis)) for a in area], 1)
    snv, _ = build(PREPROCESS, "snv").transform(X, axis)
    np.testing.assert_allclose(snv.mean(axis=1), 0, atol=1e-12)
    np.testing.assert_allclose(snv.std(axis=1, ddof=1), 1)
    band, _ = build(PREPROCESS, {"name": "normalize_band", "start": 1000, "stop": 1100}).transform(X, axis)
    sel = (axis >= 1000) & (axis <= 1100)
    np.testing.assert_allclose(band[:, sel].max(axis=1), 1)


def test_spike_removal_removes_cosmic_rays(reference_cases: list[ReferenceCase]) -> None:
    c = reference_cases[0]
    y = c.intensities.copy()
    hits = [200, 640, 641, 1100]
    spiked = y.copy()
    spiked[hits] += 8000.0
    step = build(PREPROCESS, "spike_removal")
    out, _ = step.transform(np.vstack([spiked, y]), c.wavenumbers)
    assert np.abs(out[0, hits] - y[hits]).max() < 0.1 * np.ptp(y)
    away = np.ones(y.size, dtype=bool)
    for h in hits:
        away[max(h - 2, 0) : h + 3] = False
    np.testing.assert_array_equal(out[0, away], y[away])
    assert np.count_nonzero(out[1] != y) <= 0.01 * y.size  # the clean spectrum is left (nearly) alone


def test_spike_removal_guards_zero_mad() -> None:
    """Quantised data: most first differences are 0, so MAD = 0; the guard still finds the spike only."""
    y = np.repeat(np.arange(50.0), 8)[:300]
    y[150] += 40.0
    out, _ = build(PREPROCESS, "spike_removal").transform(y[None], np.arange(300.0))
    assert np.isfinite(out).all()
    assert abs(out[0, 150] - y[149]) <= 1.0
    changed = np.flatnonzero(out[0] != y)
    assert set(changed) <= {149, 150, 151}
    flat = np.zeros((1, 50))
    out, _ = build(PREPROCESS, "spike_removal").transform(flat, np.arange(50.0))
    np.testing.assert_array_equal(out, flat)


def test_artifact_removal_recovers_known_scale(reference_cases: list[ReferenceCase]) -> None:
    """A measured polystyrene spectrum (ramanchada2, its own background removed) mixed into real tissue.

    Tissue and polystyrene share bands (phenylalanine ~1003 cm^-1), so a tissue spectrum alone already
    shows a small apparent scale; for ac08 and mg-1 it stays below 2 % of one unit, and mixed-in
    scales of 2 to 5 units come back within 1 %. sc06 is left out: its strong, narrow bands project onto
    the polystyrene bands with a negative apparent scale of -0.18 units (least squares attributes
    tissue signal correlated with the artifact to it), so its recovered scales are 9 % low.
    """
    from sensorbot.spectra.readers.ramanchada2 import Ramanchada2Dataset

    c = reference_cases[0]
    (pst, *_) = Ramanchada2Dataset(materials=["polystyrene"], instruments=["FMNT-M_Ho785"]).load_spectra()
    raw = np.interp(c.wavenumbers, pst.wavenumbers, pst.intensities)
    artifact, _ = build(PREPROCESS, "adaptive_minmax").transform(raw[None], c.wavenumbers)
    artifact = artifact[0]
    tissue = np.vstack([np.interp(c.wavenumbers, r.wavenumbers, r.intensities) for r in reference_cases[:2]])
    unit = np.ptp(tissue, axis=1, keepdims=True) / np.ptp(artifact)  # per tissue spectrum
    scales = np.array([[0.0, 2.0, 3.0, 5.0]]) * unit
    X = (tissue[:, None, :] + scales[:, :, None] * artifact).reshape(-1, c.wavenumbers.size)
    step = build(
        PREPROCESS,
        {
            "name": "artifact_removal",
            "artifact_wavenumbers": c.wavenumbers.tolist(),
            "artifact_intensities": artifact.tolist(),
            "poly_order": 5,
        },
    )
    out, _ = step.transform(X, c.wavenumbers)
    found = step.scale_.reshape(scales.shape)
    assert (found[:, :1] <= 0.02 * unit).all()
    np.testing.assert_allclose(found[:, 1:], scales[:, 1:], rtol=0.01)
    # The closed form equals scipy's NNLS on [artifact | polynomial | -polynomial] (polynomial free).
    w = c.wavenumbers
    V = np.vander(2 * (w - w[0]) / (w[-1] - w[0]) - 1, 6, increasing=True)
    A = np.column_stack([artifact, V, -V])
    for row in (0, 5, 7):
        coef, _ = nnls(A, X[row], maxiter=5000)
        assert step.scale_[row] == pytest.approx(coef[0], rel=1e-6, abs=1e-9 * unit.max())
    np.testing.assert_allclose(out[3], X[3] - step.scale_[3] * artifact)


def test_morphological_2d_equals_the_literal_raster_closing() -> None:
    """The fast column-interval form equals scipy's binary closing of the rasterised curve."""
    rng = np.random.default_rng(1)
    levels, radius = 60, 7
    x = np.arange(150)
    h = 20 + 10 * np.sin(x / 9) + rng.normal(0, 2, x.size) + (rng.random(x.size) < 0.05) * 25
    h = np.clip(np.round(h), 0, levels).astype(int)
    pad = 3 * radius
    hp = np.pad(h, pad, mode="edge") + pad
    above = np.arange(levels + 2 * pad + 1)[:, None] >= hp[None, :]
    u = np.arange(-radius, radius + 1)
    disk = u[:, None] ** 2 + u[None, :] ** 2 <= radius**2
    closed = ndimage.binary_closing(above, structure=disk)
    expected = np.argmax(closed, axis=0)[pad:-pad] - pad
    np.testing.assert_array_equal(_closed_floor(h[None], levels, radius)[0], expected)
    assert (expected <= h).all() and (expected < h).any()


def test_morphological_2d_is_the_rolling_circle_on_a_raster(reference_cases: list[ReferenceCase]) -> None:
    c = reference_cases[2]
    levels, radius = 400, 40
    morph = Morphological2D(radius=radius, levels=levels)
    morph.transform(c.intensities[None], c.wavenumbers)
    spacing = float(np.mean(np.diff(c.wavenumbers)))
    level = c.span / levels
    rolling = RollingCircle(radius=radius * spacing, aspect=level / spacing)
    rolling.transform(c.intensities[None], c.wavenumbers)
    diff = np.abs(morph.background_[0] - rolling.background_[0])
    assert diff.max() <= 2.5 * level  # one level of rounding each way plus the disk's integer rows
    assert (rolling.background_[0] <= c.intensities + 1e-9).all()
    assert (morph.background_[0] <= c.intensities + level).all()


def test_morphological_radius_can_follow_fs(reference_cases: list[ReferenceCase]) -> None:
    c0, c2 = reference_cases[0], reference_cases[2]
    X = np.vstack([c0.intensities, np.interp(c0.wavenumbers, c2.wavenumbers, c2.intensities)])
    step = Morphological2D(radius_from_fs=True, fs_radii=[120, 90, 60, 40, 30, 20])
    step.transform(X, c0.wavenumbers)
    assert step.radius_.tolist() == [60, 90]  # FS 2.4 -> third interval, FS 0.23 -> second


def test_exclude_drops_the_points_of_every_band_and_keeps_the_rest(batch: tuple[np.ndarray, np.ndarray]) -> None:
    X, axis = batch
    step = build(PREPROCESS, {"name": "exclude", "bands": [[1100, 1170], [800, 900.5]]})
    out, new = step.fit_transform(X, axis)
    keep = ~(((axis >= 800) & (axis <= 900.5)) | ((axis >= 1100) & (axis <= 1170)))
    assert 0 < np.count_nonzero(~keep) < axis.size
    np.testing.assert_array_equal(new, axis[keep])
    np.testing.assert_array_equal(out, X[:, keep])
    with pytest.raises(ValueError, match=r"exclude: the bands .* leave 0 points of the axis"):
        build(PREPROCESS, {"name": "exclude", "bands": [[0, 10000]]}).transform(X, axis)


def test_crop_and_bin(batch: tuple[np.ndarray, np.ndarray]) -> None:
    from sensorbot.spectra.binning import resample

    X, axis = batch
    out, new = build(PREPROCESS, {"name": "crop", "start": 800, "stop": 900}).transform(X, axis)
    sel = (axis >= 800) & (axis <= 900)
    np.testing.assert_array_equal(new, axis[sel])
    np.testing.assert_array_equal(out, X[:, sel])
    out, new = build(PREPROCESS, {"name": "bin", "start": 700, "stop": 1700, "step": 4}).transform(X, axis)
    ref_axis, ref, _ = resample(axis, X, 700, 1700, 4)
    np.testing.assert_array_equal(new, ref_axis)
    np.testing.assert_array_equal(out, ref)
    with pytest.raises(ValueError):
        build(PREPROCESS, {"name": "bin", "start": 100, "stop": 1700, "step": 4}).transform(X, axis)
