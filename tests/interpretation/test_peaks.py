"""Peak characterization (seed §3.5.4.2): synthetic peaks with known parameters, scipy oracles, real polystyrene."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal, stats

from sensorbot.registry import ANALYSIS, DATASET, ConfigError, build
from sensorbot.spectra.band_lookup import BandLookup
from sensorbot.spectra.peak_characterization import PeakCharacterization, gaussian_lorentzian, recorded_maxima

# a, c (cm^-1), w (HWHM, cm^-1), r; well separated so neighbours' tails hardly reach each other's region
KNOWN = [(1.0, 600.3, 6.0, 0.3), (0.6, 1001.0, 4.0, 0.8), (0.8, 1300.6, 10.0, 0.5), (0.45, 1655.2, 8.0, 0.15)]
AXIS = np.arange(400.0, 1800.0, 1.0)


def known_spectrum() -> np.ndarray:
    return sum(gaussian_lorentzian(AXIS, *p) for p in KNOWN)


def test_model_is_eq_3_1_against_scipy_distributions() -> None:
    x = np.linspace(900, 1100, 401)
    a, c, w = 2.5, 1003.0, 7.0
    # r = 1: a Gaussian with HWHM w, i.e. sigma = w / sqrt(2 ln 2); r = 0: a Cauchy (Lorentzian) with scale w.
    gauss = stats.norm.pdf(x, c, w / np.sqrt(2 * np.log(2)))
    np.testing.assert_allclose(gaussian_lorentzian(x, a, c, w, 1.0), a * gauss / gauss.max(), rtol=1e-12)
    np.testing.assert_allclose(gaussian_lorentzian(x, a, c, w, 0.0), a * np.pi * w * stats.cauchy.pdf(x, c, w))
    for r in (0.0, 0.3, 1.0):  # both terms fall to half height at c ± w
        np.testing.assert_allclose(gaussian_lorentzian(np.array([c - w, c + w]), a, c, w, r), a / 2)
    np.testing.assert_array_equal(gaussian_lorentzian(x, a, c, w, 0.4, skew=0.0), gaussian_lorentzian(x, a, c, w, 0.4))


@pytest.mark.parametrize("method", ["nelder_mead", "least_squares"])
def test_recovers_known_peaks(method: str) -> None:
    result = PeakCharacterization(method=method).characterize(AXIS, known_spectrum(), "synthetic")
    peaks = result.peaks.sort_values("centre_cm").reset_index(drop=True)
    assert len(peaks) == len(KNOWN), peaks
    for (_, row), (a, c, w, r) in zip(peaks.iterrows(), KNOWN, strict=True):
        assert abs(row["candidate_cm"] - c) <= 1.0  # the window maximum: within one point
        assert abs(row["centre_cm"] - c) <= 1.0
        assert row["width_cm"] == pytest.approx(w, rel=0.05)
        assert row["fwhm_cm"] == pytest.approx(2 * w, rel=0.05)
        assert row["amplitude"] == pytest.approx(a, rel=0.05)
        assert abs(row["gaussian_ratio"] - r) <= 0.05
        assert row["r2"] > 0.999
        assert row["converged"]
        assert row["region_start_cm"] < c < row["region_end_cm"]
    assert result.notes == []


def test_kept_candidates_match_scipy_find_peaks() -> None:
    y = known_spectrum()
    analysis = PeakCharacterization()
    kept = analysis.candidates(AXIS, y).query("kept")["index"].to_numpy()
    oracle, _ = signal.find_peaks(y, height=0.01 * y.max())
    np.testing.assert_array_equal(np.sort(kept), oracle)


def test_sliding_window_records_each_new_maximum() -> None:
    y = np.array([0, 1, 5, 1, 0, 0, 2, 9, 2, 0, 0], dtype=float)
    # windows starting at 0..8 have their maximum at 2 2 2 3 6 7 7 7 8: each change is recorded once
    np.testing.assert_array_equal(recorded_maxima(y, 3), [2, 3, 6, 7, 8])
    analysis = PeakCharacterization(window_cm=2.0, min_points=4, search_start_cm=None)  # an index axis
    table = analysis.candidates(np.arange(y.size, dtype=float), y)
    assert table.query("kept")["index"].tolist() == [2, 7]
    assert set(table.query("not kept")["reason"]) == {"not a maximum (the window slid along a slope)"}


def test_nelder_mead_and_least_squares_agree_on_clean_peaks() -> None:
    result = PeakCharacterization(method="both").characterize(AXIS, known_spectrum())
    nm = result.peaks.query("method == 'nelder_mead'").set_index("candidate_cm")
    ls = result.peaks.query("method == 'least_squares'").set_index("candidate_cm")
    assert len(nm) == len(ls) == len(KNOWN)
    np.testing.assert_allclose(nm["centre_cm"], ls["centre_cm"], atol=0.02)
    np.testing.assert_allclose(nm["width_cm"], ls["width_cm"], rtol=2e-3)
    np.testing.assert_allclose(nm["gaussian_ratio"], ls["gaussian_ratio"], atol=5e-3)
    np.testing.assert_allclose(nm["r2"], ls["r2"], atol=1e-5)


def test_noise_keeps_fits_close() -> None:
    y = known_spectrum() + 0.003 * np.random.default_rng(3).standard_normal(AXIS.size)
    result = PeakCharacterization(min_height_fraction=0.1).characterize(AXIS, y)
    centres = np.sort(result.peaks["centre_cm"].to_numpy())
    np.testing.assert_allclose(centres, [p[1] for p in KNOWN], atol=1.0)
    assert (result.peaks["r2"] > 0.98).all()


def test_skew_parameter_fits_a_skewed_peak_better() -> None:
    x = np.arange(900.0, 1100.0, 1.0)
    y = gaussian_lorentzian(x, 1.0, 1000.0, 8.0, 0.5, skew=0.8)
    plain = PeakCharacterization(method="least_squares").characterize(x, y).peaks.iloc[0]
    skewed = PeakCharacterization(method="least_squares", skew=True).characterize(x, y).peaks.iloc[0]
    assert skewed["r2"] > plain["r2"]
    assert skewed["r2"] > 0.9999
    assert skewed["skew"] == pytest.approx(0.8, abs=0.05)
    assert np.isnan(plain["skew"])


def test_linear_baseline_option_removes_a_slope() -> None:
    y = known_spectrum() + 0.2 + 2e-4 * (AXIS - 400)
    truth = np.array([p[0] for p in KNOWN])
    plain = PeakCharacterization(method="least_squares").characterize(AXIS, y).peaks.sort_values("centre_cm")
    linear = PeakCharacterization(method="least_squares", baseline="linear").characterize(AXIS, y)
    linear = linear.peaks.sort_values("centre_cm")
    np.testing.assert_allclose(linear["centre_cm"], [p[1] for p in KNOWN], atol=1.0)
    # subtracting the line through the region ends recovers the amplitude above the local background ...
    np.testing.assert_allclose(linear["amplitude"], truth, rtol=0.05)
    # ... which Eq. 3.1 alone (no offset term) cannot
    assert np.max(np.abs(plain["amplitude"].to_numpy() / truth - 1)) > 0.05


def test_no_peaks_is_reported_not_raised() -> None:
    analysis = PeakCharacterization()
    for y in (np.linspace(0, 1, AXIS.size), np.zeros(AXIS.size)):
        result = analysis.characterize(AXIS, y, "flat")
        assert result.peaks.empty
        assert result.notes and ("no peaks" in result.notes[0])
    nan = analysis.characterize(AXIS, np.full(AXIS.size, np.nan), "failed")
    assert nan.peaks.empty and "NaN" in nan.notes[0]


def test_colliding_regions_are_flagged() -> None:
    x = np.arange(0.0, 200.0)
    # exact zeros between the peaks let both walks run across the gap, so the regions overlap
    y = np.clip(gaussian_lorentzian(x, 1, 50, 3, 0.9) - 0.05, 0, None) + np.clip(
        gaussian_lorentzian(x, 1, 120, 3, 0.9) - 0.05, 0, None
    )
    result = PeakCharacterization(method="least_squares", search_start_cm=None).characterize(x, y)
    assert len(result.peaks) == 2
    assert result.peaks["note"].str.contains("overlaps").all()
    assert any("overlap" in n for n in result.notes)


def test_fit_that_does_not_converge_is_reported() -> None:
    result = PeakCharacterization(max_iterations=10).characterize(AXIS, known_spectrum())
    assert len(result.peaks) == len(KNOWN)
    assert not result.peaks["converged"].any()
    assert result.peaks["note"].str.startswith("did not converge").all()
    assert any("did not converge" in n for n in result.notes)


def test_group_means_and_every_spectrum(pair) -> None:
    means = PeakCharacterization(min_height_fraction=0.05).analyse(pair)
    assert [s.name for s in means.spectra] == ["A", "B"]
    b = means.get("B").peaks
    assert (b["centre_cm"] - 1240).abs().min() <= 2.0
    assert (means.get("A").peaks["centre_cm"] - 1240).abs().min() > 20
    each = PeakCharacterization(min_height_fraction=0.2, target="spectra", method="least_squares").analyse(
        pair.subset([0, 1])
    )
    assert [s.name for s in each.spectra] == ["spectrum 0", "spectrum 1"]
    assert set(each.table()["spectrum"]) == {"spectrum 0", "spectrum 1"}


def test_bad_parameters_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="window_cm"):
        build(ANALYSIS, {"name": "peak_characterization", "window_cm": 0})
    with pytest.raises(ConfigError, match="method"):
        build(ANALYSIS, {"name": "peak_characterization", "method": "simplex"})
    with pytest.raises(ConfigError, match="min_points"):
        build(ANALYSIS, {"name": "peak_characterization", "skew": True, "min_points": 4})


def test_polystyrene_bands_of_real_ramanchada2_spectra(shared_data) -> None:
    """Real raw polystyrene spectra (two instruments, 532/785 nm): peaks near 1001 and 1602 cm^-1 are found and
    the band table names polystyrene for them (ASTM E1840 positions 1001.4 and 1602.3 cm^-1)."""
    from pybaselines import Baseline

    dataset = build(
        DATASET, {"name": "ramanchada2", "materials": ["polystyrene"], "instruments": ["ICV_BW532", "ICV_BW785"]}
    )
    spectra = dataset.load_spectra()
    assert len(spectra) >= 3
    table = BandLookup().table()
    for spectrum in spectra:
        keep = (spectrum.wavenumbers > 200) & (spectrum.wavenumbers < 2000)
        x, y = spectrum.wavenumbers[keep], spectrum.intensities[keep]
        y = y - Baseline(x).arpls(y, lam=1e6)[0]  # independent background removal (pybaselines)
        peaks = PeakCharacterization(min_height_fraction=0.05, method="least_squares").characterize(x, y).peaks
        centres = peaks["centre_cm"].to_numpy()
        for band in (1001.4, 1602.3):
            nearest = centres[np.argmin(np.abs(centres - band))]
            assert abs(nearest - band) <= 3.0, (spectrum.name, band, nearest)
            assert "polystyrene" in table.components_near(nearest, 8.0)
        assigned = [c for c in centres if "polystyrene" in table.components_near(c, 8.0)]
        assert len(assigned) >= 4, (spectrum.name, centres)


def test_search_is_confined_to_the_valid_range_above_the_notch_edge() -> None:
    # A laser-line filter edge: a steep rise to a maximum near 90 cm^-1, then a real band at 600 cm^-1.
    x = np.arange(-30.0, 900.0, 1.0)
    y = gaussian_lorentzian(x, 1.0, 90.0, 15.0, 0.5) + gaussian_lorentzian(x, 0.5, 600.0, 6.0, 0.5)
    default = PeakCharacterization().characterize(x, y, "edge")
    assert default.peaks["candidate_cm"].tolist() == [600.0]
    dropped = default.candidates[np.isclose(default.candidates["position_cm"], 90.0)]
    assert dropped["reason"].str.contains("outside the search range 150").all() and len(dropped) == 1
    everywhere = PeakCharacterization(search_start_cm=None).characterize(x, y, "edge")
    assert sorted(everywhere.peaks["candidate_cm"]) == [90.0, 600.0]
    confined = PeakCharacterization(search_start_cm=None, search_stop_cm=300.0).characterize(x, y, "edge")
    assert confined.peaks["candidate_cm"].tolist() == [90.0]
    with pytest.raises(ValueError, match="search_stop_cm"):
        PeakCharacterization(search_start_cm=500.0, search_stop_cm=400.0)


def test_fits_below_min_r2_are_listed_as_poor() -> None:
    # A triangular band: Eq. 3.1 fits it with R² ≈ 0.98, below a strict threshold, above a loose one.
    x = np.arange(400.0, 800.0, 1.0)
    y = np.clip(1.0 - np.abs(x - 600.0) / 20.0, 0.0, None) + 0.01
    strict = PeakCharacterization(min_r2=0.999).characterize(x, y, "triangle")
    r2 = float(strict.peaks["r2"].iloc[0])
    assert 0.9 < r2 < 0.999
    assert any(n.startswith("1 poor fits, R² below peaks.min_r2=0.999: 600.0 cm^-1") for n in strict.notes)
    assert strict.peaks["note"].iloc[0] == f"poor fit: R² {r2:.2f} < 0.999"
    loose = PeakCharacterization(min_r2=0.9).characterize(x, y, "triangle")
    assert not any("poor" in n for n in loose.notes) and loose.peaks["note"].iloc[0] == ""
