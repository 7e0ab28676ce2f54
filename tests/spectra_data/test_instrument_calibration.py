"""Wavenumber (Neon + silicon) and intensity (NIST SRM) calibration: synthetic truth, certificates, bad standards."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from omegaconf import OmegaConf

from sensorbot.experiments.base import RunContext
from sensorbot.registry import DATASET, EXPERIMENT, PREPROCESS, build
from sensorbot.spectra.instrument import intensity_calibration as ic
from sensorbot.spectra.instrument import wavenumber_calibration as wc
from sensorbot.spectra.instrument.instruments import calibrate_groups
from sensorbot.spectra.model import Spectrum

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data" / "ramanchada2"


def shared_data() -> Path:
    if not DATA.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"shared data missing at {DATA} (CI is set)")
        pytest.skip(f"shared data not found at {DATA}")
    return DATA


def reported_axis(pixel: np.ndarray) -> np.ndarray:
    """What the synthetic instrument believes each pixel's shift is (cm⁻¹): a plain linear model."""
    return 150.0 + 2950.0 * pixel / 1999.0


def true_shift(pixel: np.ndarray) -> np.ndarray:
    """The known true pixel → shift mapping: the reported one plus a smooth error of a few cm⁻¹."""
    t = pixel / 1999.0
    return reported_axis(pixel) + 4.0 - 7.0 * t + 6.0 * t**2 - 2.0 * t**3


def neon_lamp(shift: np.ndarray) -> np.ndarray:
    """Noiseless counts of a Neon lamp at 785 nm at the true shifts ``shift`` (its lines in 150–3100 cm⁻¹)."""
    lines = wc.neon_lines()
    centres = wc.shift_of_wavelength(785.0, lines["wavelength_nm"].to_numpy())
    keep = (centres > 150) & (centres < 3100)
    y = np.full(shift.size, 50.0)
    for c, h in zip(centres[keep], lines["relative_intensity"].to_numpy()[keep], strict=True):
        y += 40.0 * h * np.exp(-0.5 * ((shift - c) / 2.5) ** 2)
    return y


def synthetic(band: float | None = None, height: float = 1000.0) -> dict[str, np.ndarray]:
    """A Neon lamp at 785 nm (or one Lorentzian band) on 2000 pixels, with the reported (wrong) axis."""
    pixel = np.arange(2000.0)
    shift = true_shift(pixel)
    y = neon_lamp(shift)
    if band is not None:
        y = 50.0 + height / (1 + ((shift - band) / 3.0) ** 2)
    noise = np.random.default_rng(1).normal(0, 2.0, pixel.size)
    return {"reported": reported_axis(pixel), "shift": shift, "y": y + noise}


def test_lines_on_the_coarse_end_of_a_spectrograph_are_fitted_and_matched() -> None:
    # the step in cm^-1 falls from 2.6 to 1.1 along the detector, as on the 785 nm B&W Tek of the ramanchada2
    # data; a window sized by the median step held under 6 points on the coarse end and lost its lines there
    pixel = np.arange(2000.0)
    reported = -250.0 + 2.6 * pixel - 0.000375 * pixel**2
    shift = reported + 3.0 - 0.001 * reported
    lines = wc.neon_lines()
    centres = wc.shift_of_wavelength(785.0, lines["wavelength_nm"].to_numpy())
    keep = (centres > -200) & (centres < reported[-1] - 20)
    y = np.full(pixel.size, 50.0)
    for c, h in zip(centres[keep], lines["relative_intensity"].to_numpy()[keep], strict=True):
        y += 40.0 * h * np.exp(-0.5 * ((shift - c) / 3.0) ** 2)
    y += np.random.default_rng(2).normal(0, 2.0, pixel.size)
    cal = wc.calibrate_wavenumber((reported, y, "neon.txt"), 785.0, [])
    matched = np.array([r["measured"] for r in cal.lines if r["used"]])
    assert np.count_nonzero(matched < 1000) >= 8, np.sort(matched)
    coarse = (reported > 150) & (reported < 1000)
    assert np.abs(cal.apply(reported) - shift)[coarse].max() <= 0.1


def test_the_correction_continues_along_its_tangent_beyond_the_lines() -> None:
    cal = wc.WavenumberCalibration("i", 785.0, (1000.0, 2000.0), [1.0, 0.5, 2.0])
    slope = (0.5 + 2 * 2.0 * -1.0) * 2 / 1000.0  # d correction / dx at the domain's lower end
    x = np.array([500.0, 1000.0, 1500.0, 2000.0, 2600.0])
    got = cal.apply(x) - x
    inside = 1.0 + 0.5 * np.array([-1.0, 0.0, 1.0]) + 2.0 * np.array([-1.0, 0.0, 1.0]) ** 2
    np.testing.assert_allclose(got[1:4], inside)
    np.testing.assert_allclose(got[0], inside[0] - 500.0 * slope)
    np.testing.assert_allclose(got[4], inside[2] + 600.0 * (0.5 + 2 * 2.0) * 2 / 1000.0)


def test_synthetic_neon_recovers_the_pixel_mapping() -> None:
    neon, silicon = synthetic(), synthetic(band=wc.SILICON_SHIFT)
    settings = wc.WavenumberSettings(poly_order=3)
    cal = wc.calibrate_wavenumber(
        (neon["reported"], neon["y"], "neon.txt"), 785.0, [(silicon["reported"], silicon["y"], "si.txt")], settings
    )
    error = cal.apply(neon["reported"]) - neon["shift"]
    assert sum(r["used"] for r in cal.lines) >= 20
    # the mapping is known where lines are: over the matched lines' range (beyond it the tangent continues)
    lines = (neon["reported"] >= cal.domain[0]) & (neon["reported"] <= cal.domain[1])
    used = [r["measured"] for r in cal.lines if r["used"]]
    assert cal.domain == (min(used), max(used)) and cal.domain[1] - cal.domain[0] > 2500
    assert np.abs(error[lines]).max() <= 0.05, np.abs(error[lines]).max()
    assert abs(cal.silicon_offset) < 0.05  # the Neon fit already put silicon at 520.45
    # the stored calibration round-trips and applies as a registered preprocess step
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"wt_cal_{os.getpid()}.json"
    path.write_text(cal.to_json())
    step = build(PREPROCESS, {"name": "wavenumber_calibration", "file": str(path)})
    X, axis = step.fit_transform(neon["y"][None, :], neon["reported"])
    np.testing.assert_allclose(axis, cal.apply(neon["reported"]))
    np.testing.assert_array_equal(X[0], neon["y"])
    path.unlink()


def test_silicon_fixes_a_laser_wavelength_error() -> None:
    """A laser 0.2 nm off shifts every band by the same amount; silicon's band brings it back."""
    neon = synthetic()
    silicon = synthetic(band=wc.SILICON_SHIFT - 3.1)  # the instrument sees silicon 3.1 cm^-1 low
    cal = wc.calibrate_wavenumber(
        (neon["reported"], neon["y"], "n"),
        785.0,
        [(silicon["reported"], silicon["y"], "s")],
        wc.WavenumberSettings(poly_order=3),
    )
    assert cal.silicon_offset == pytest.approx(3.1, abs=0.05)


def test_optical_paths_of_one_laser_share_the_pooled_silicon_zero() -> None:
    """The laser is 3.1 cm^-1 off on every path; path b's one silicon sample reads 1.2 cm^-1 further off."""
    neon = synthetic()

    def spectrum(instrument: str, path: str, material: str, band: float | None = None) -> Spectrum:
        s = synthetic(band=band) if band is not None else neon
        source = f"{instrument}_{path}_{material}_{band}.txt"
        meta = {"instrument": instrument, "OP": path, "material": material, "laser_wl": 785, "source": source}
        return Spectrum(s["reported"], s["y"], meta)

    spectra = [
        spectrum("X", "a", "neon"),
        spectrum("X", "a", "silicon", wc.SILICON_SHIFT - 3.1),
        spectrum("X", "a", "silicon", wc.SILICON_SHIFT - 3.12),
        spectrum("X", "b", "neon"),
        spectrum("X", "b", "silicon", wc.SILICON_SHIFT - 4.3),
        spectrum("X", "c", "polystyrene"),  # no standard of its own: takes a's Neon fit and the pooled zero
        spectrum("Y", "a", "neon"),
        spectrum("Y", "a", "silicon", wc.SILICON_SHIFT - 4.3),
    ]
    settings = wc.WavenumberSettings(poly_order=3)
    alone = calibrate_groups(spectra, wavenumber=settings)
    assert alone["X_b"].wavenumber.silicon_offset == pytest.approx(4.3, abs=0.05)
    pooled = calibrate_groups(spectra, wavenumber=settings, zero_by=["instrument"])
    for group in ("X_a", "X_b"):
        assert pooled[group].wavenumber.silicon_offset == pytest.approx(3.12, abs=0.05)
        assert pooled[group].zero_from == ["X_a", "X_b"]
        assert pooled[group].report()["silicon_zero_from"] == "X_a,X_b"
    # X_c measured no silicon: it gets the pool's zero and adds nothing to it
    assert pooled["X_c"].wavenumber.silicon_offset == pooled["X_a"].wavenumber.silicon_offset
    # another instrument's laser is its own
    assert pooled["Y_a"].wavenumber.silicon_offset == pytest.approx(4.3, abs=0.05)
    assert pooled["Y_a"].zero_from == ["Y_a"]
    with pytest.raises(ValueError, match=r"zero_by: group X_a has no metadata \['laser'\]"):
        calibrate_groups(spectra, wavenumber=settings, zero_by=["laser"])


def stitched_lamp() -> dict[str, np.ndarray]:
    """A Neon lamp at 785 nm stitched from three detector windows (a multi-window acquisition): each window
    has its own spacing and its own error (offset and slope, cm⁻¹), and the axis is written with two decimals."""
    windows = [
        (150.0, 1150.0, 1.2437, 0.6, 0.001),
        (1150.3, 2150.0, 0.9871, -0.9, -0.0015),
        (2150.2, 3100.0, 0.8113, 0.3, 0.0),
    ]
    reported, shift = [], []
    for start, stop, step, offset, slope in windows:
        x = np.arange(start, stop, step)
        reported.append(x)
        shift.append(x + offset + slope * (x - (start + stop) / 2))
    reported, shift = np.round(np.concatenate(reported), 2), np.concatenate(shift)
    y = neon_lamp(shift) + np.random.default_rng(3).normal(0, 2.0, reported.size)
    return {"reported": reported, "shift": shift, "y": y}


def test_a_stitched_lamp_is_calibrated_window_by_window() -> None:
    lamp = stitched_lamp()
    assert wc.find_seams(lamp["reported"], 0.02) == pytest.approx([1149.5, 2149.7], abs=1.5)
    cal = wc.calibrate_wavenumber((lamp["reported"], lamp["y"], "stitched.txt"), 785.0, [])
    # the Neon lines alone choose the window model: one polynomial cannot follow the jumps between windows
    assert cal.loo_rms["windows"] < 0.05 < 0.3 < cal.loo_rms["global"], cal.loo_rms
    assert [w["lines"] >= 3 for w in cal.windows] == [True, True, True]
    used = np.array([r["measured"] for r in cal.lines if r["used"]])
    covered = (lamp["reported"] >= used.min()) & (lamp["reported"] <= used.max())
    # a seam without an irregular step (a bare change of spacing) is placed to within a point
    for seam in cal.windows[0]["stop"], cal.windows[1]["stop"]:
        covered[np.abs(lamp["reported"] - seam) < 1.5] = False
    error = cal.apply(lamp["reported"]) - lamp["shift"]
    assert np.abs(error[covered]).max() <= 0.05, np.abs(error[covered]).max()
    never = wc.calibrate_wavenumber(
        (lamp["reported"], lamp["y"], "stitched.txt"), 785.0, [], wc.WavenumberSettings(windows="never")
    )
    assert never.windows == [] and np.abs(never.apply(lamp["reported"]) - lamp["shift"])[covered].max() > 0.5
    # window 2 now starts below window 1's end: its overlapping points go, the axis ascends
    axis, keep = cal.calibrate(lamp["reported"])
    assert 0 < np.count_nonzero(~keep) < 5 and np.all(np.diff(axis[keep]) > 0)
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"wt_stitched_{os.getpid()}.json"
    path.write_text(cal.to_json())
    json_constants = []
    __import__("json").loads(path.read_text(), parse_constant=json_constants.append)
    assert json_constants == []  # open window ends are null, not Infinity: strict JSON
    step = build(PREPROCESS, {"name": "wavenumber_calibration", "file": str(path)})
    X, stepped = step.fit_transform(lamp["y"][None, :], lamp["reported"])
    np.testing.assert_array_equal(stepped, axis[keep])
    np.testing.assert_array_equal(X[0], lamp["y"][keep])
    path.unlink()
    # a single-window spectrum of the instrument (no seams of its own) gets the global polynomial
    single = np.round(np.linspace(200.0, 3000.0, 1400), 2)
    np.testing.assert_allclose(cal.apply(single), cal.neon_only(single, windows=False) + cal.silicon_offset)


def test_six_significant_digits_are_not_seams() -> None:
    # exports with six significant digits write 999.852 and 1000.14: the rounding step grows tenfold at 1000
    assert wc.written_steps(np.array([988.739, 1000.14, 1016.0])).tolist() == [0.001, 0.01, 1.0]
    axis = np.array([float(f"{v:.6g}") for v in 120.113 + 0.2913 * np.arange(8000)])
    assert wc.find_seams(axis, 0.02) == []


def test_bad_standards_name_the_file() -> None:
    neon = synthetic()
    with pytest.raises(wc.StandardError, match=r"lamp_532\.txt: .*532 nm.*is the laser wavelength right"):
        wc.calibrate_wavenumber((neon["reported"], neon["y"], "lamp_532.txt"), 532.0, [])
    flat = np.full(neon["y"].size, 30.0) + np.random.default_rng(2).normal(0, 1, neon["y"].size)
    with pytest.raises(wc.StandardError, match=r"dark\.txt: .*is this a Neon lamp spectrum"):
        wc.calibrate_wavenumber((neon["reported"], flat, "dark.txt"), 785.0, [])
    clipped = np.minimum(neon["y"], 0.5 * neon["y"].max())
    with pytest.raises(wc.StandardError, match=r"long\.txt: saturated: \d+ consecutive points"):
        wc.calibrate_wavenumber((neon["reported"], clipped, "long.txt"), 785.0, [])
    axis = np.linspace(100, 3400, 1500)
    with pytest.raises(wc.StandardError, match=r"srm\.txt: SRM2241 is certified for 785 nm .* 532 nm"):
        ic.calibrate_intensity(axis, np.ones_like(axis), 532.0, "srm.txt", srm="SRM2241")


def test_an_srm_recorded_with_another_point_spacing_than_its_lamp_is_refused() -> None:
    axis = np.linspace(150, 3400, 1200)
    srm = 5000.0 * np.nan_to_num(ic.certified_response("SRM2241", axis)) + 20.0
    refused = r"nist\.txt: recorded at 2\.71 cm\^-1 per point, .* at 0\.22: another grating"
    with pytest.raises(wc.StandardError, match=refused):
        ic.calibrate_intensity(axis, srm, 785.0, "nist.txt", spacing=2.71, lamp_spacing=0.22)
    assert ic.calibrate_intensity(axis, srm, 785.0, "nist.txt", spacing=2.71, lamp_spacing=2.6).srm == "SRM2241"


def test_the_horiba_785_nm_srm_of_another_grating_is_not_applied() -> None:
    """FMNT-M_Ho785, optical path 03: its NIST spectrum has 1024 points at 3.04 cm⁻¹, its Neon lamp (and
    polystyrene) 10257 stitched points at 0.22 cm⁻¹. The group keeps its wavenumber calibration, no SRM one."""
    shared_data()
    task = yaml.safe_load((REPO / "conf" / "experiment" / "instrument_calibration.yaml").read_text())["task"]
    spectra = build(DATASET, {"name": "ramanchada2", "path": str(DATA), "instruments": ["FMNT-M_Ho785"]}).load_spectra()
    standards = [s for s in spectra if s.metadata["OP"] == "03" and s.metadata["material"] in ("neon", "NIST_SRM")]
    assert {s.metadata["material"] for s in standards} == {"neon", "NIST_SRM"}
    calibration = calibrate_groups(
        standards,
        wavenumber=wc.WavenumberSettings(**task["wavenumber"]),
        intensity=ic.IntensitySettings(**task["intensity"]),
    )["FMNT-M_Ho785_03"]
    assert calibration.wavenumber is not None and calibration.intensity is None
    assert any(
        "NIST785_Lens_80000x5_2.txt: recorded at 3.04 cm^-1 per point" in note and "at 0.22" in note
        for note in calibration.notes
    ), calibration.notes


def test_srm_curves_reproduce_reference_values() -> None:
    """The certified curves at tabulated shifts, as ramanchada2 1.5.0 evaluates its copy of the certificates
    (an independent implementation; the certificates' own tables were not available offline)."""
    np.testing.assert_allclose(
        ic.certified_response("SRM2241", np.array([200, 500, 1000, 1500, 2000, 3000, 3500.0])),
        [0.1420871877, 0.2179439438, 0.396708, 0.6298252687, 0.8537565, 0.9806016, 0.8471802187],
        rtol=1e-9,
    )
    np.testing.assert_allclose(
        ic.certified_response("SRM2242a", np.array([150, 500, 1000, 2000, 3000, 4000.0])),
        [0.05590646364, 0.110709582, 0.2591642012, 0.7428771292, 0.9989586966, 0.7522448527],
        rtol=1e-9,
    )
    assert np.isnan(ic.certified_response("SRM2241", np.array([100.0, 3600.0]))).all()
    assert ic.standard_for_laser(785) == "SRM2241" and ic.standard_for_laser(532.1) == "SRM2242a"


def test_intensity_correction_undoes_a_known_response() -> None:
    axis = np.linspace(150, 3400, 1200)
    response = 0.3 + np.exp(-0.5 * ((axis - 1200) / 900) ** 2)  # the instrument's (unknown) response
    srm = 5000.0 * ic.certified_response("SRM2241", axis) * response
    srm = np.where(np.isfinite(srm), srm, 0.0) + 20.0
    cal = ic.calibrate_intensity(axis, srm, 785.0, "srm.txt", settings=ic.IntensitySettings(dark=20.0))
    sample = 100 * response
    cut, corrected = cal.apply(axis, sample[None, :])
    flat = corrected[0] / np.median(corrected[0])
    inner = (cut > 300) & (cut < 3300)
    assert np.abs(flat[inner] - 1).max() < 0.02


def test_instrument_calibration_experiment_and_calibrated_dataset(tmp_path: Path) -> None:
    shared_data()
    task = yaml.safe_load((REPO / "conf" / "experiment" / "instrument_calibration.yaml").read_text())["task"]
    task["store"] = str(tmp_path / "store")
    cfg = {"dataset": {"name": "ramanchada2", "path": str(DATA), "instruments": ["ICV_BW785", "FNMT-B_BW785"]}}
    ctx = RunContext(cfg=OmegaConf.create({**cfg, "task": task}), output_dir=tmp_path / "run")
    metrics = build(EXPERIMENT, ctx.cfg.task).run(ctx)
    report = pd.read_csv(tmp_path / "run" / "instrument_calibration" / "report.tsv", sep="\t")
    own = report.set_index("group").loc["ICV_BW785_100"]
    assert own["neon_file"] == "Ne_785nm_x20_50ms.txt" and own["n_lines_used"] >= 15
    assert own["neon_rms_residual_cm1"] < 0.5 and own["srm"] == "SRM2241"
    # zero_by: [instrument]: the three objectives of the one 785 nm laser share one silicon zero
    paths = report.set_index("group").loc[["ICV_BW785_020", "ICV_BW785_050", "ICV_BW785_100"]]
    assert paths["silicon_offset_cm1"].nunique() == 1
    assert set(paths["silicon_zero_from"]) == {"ICV_BW785_020,ICV_BW785_050,ICV_BW785_100"}
    # the "Neon" file of FNMT-B_BW785 is a NIST SRM spectrum: refused, by name
    bad = report.set_index("group").loc["FNMT-B_BW785_20x", "notes"]
    assert "NIST_785nm_100%_2500msx3_1.txt" in bad and "is this a Neon lamp spectrum" in bad
    assert metrics["n_wavenumber_calibrated"] >= 3
    assert (tmp_path / "run" / "figures" / "wavenumber_calibration.png").stat().st_size > 10_000
    assert (tmp_path / "run" / "instrument_calibration" / "ICV_BW785_100.lines.tsv").is_file()
    # the stored calibrations, applied by the dataset option, move polystyrene's 1001.4 band onto its value
    raw = build(DATASET, {**cfg["dataset"], "materials": ["polystyrene"]}).load_spectra()
    calibrated = build(
        DATASET, {**cfg["dataset"], "materials": ["polystyrene"], "calibrated": task["store"]}
    ).load_spectra()
    assert all(s.metadata["wavenumber_calibrated"] for s in calibrated)
    assert all(s.metadata["intensity_calibrated"] == (s.metadata["OP"] == "100") for s in calibrated)
    for before, after in zip(raw, calibrated, strict=True):
        group = f"{before.metadata['instrument']}_{before.metadata['OP']}"
        stored = wc.WavenumberCalibration.load(tmp_path / "store" / f"{group}.wavenumber.json")
        expected = stored.apply(before.wavenumbers)
        if after.metadata["intensity_calibrated"]:
            assert after.wavenumbers.size < before.wavenumbers.size  # cropped to the SRM curve's range
            np.testing.assert_allclose(after.wavenumbers, expected[np.isin(expected, after.wavenumbers)])
        else:
            np.testing.assert_allclose(after.wavenumbers, expected)
            np.testing.assert_array_equal(after.intensities, before.intensities)
    assert isinstance(calibrated[0], Spectrum)


def test_the_stitched_633_nm_horiba_is_calibrated_window_by_window(tmp_path: Path) -> None:
    """TOP_Ho633's spectra are stitched from detector windows: its Neon lines choose the window model."""
    shared_data()
    task = yaml.safe_load((REPO / "conf" / "experiment" / "instrument_calibration.yaml").read_text())["task"]
    task["store"] = str(tmp_path / "store")
    cfg = {"dataset": {"name": "ramanchada2", "path": str(DATA), "instruments": ["TOP_Ho633"]}}
    ctx = RunContext(cfg=OmegaConf.create({**cfg, "task": task}), output_dir=tmp_path / "run")
    build(EXPERIMENT, ctx.cfg.task).run(ctx)
    row = pd.read_csv(tmp_path / "run" / "instrument_calibration" / "report.tsv", sep="\t").iloc[0]
    assert row["group"] == "TOP_Ho633_010" and row["n_windows"] >= 4
    assert row["neon_loo_rms_windows_cm1"] < 0.8 * row["neon_loo_rms_global_cm1"], row.to_dict()
    raw = build(DATASET, {**cfg["dataset"], "materials": ["polystyrene"]}).load_spectra()[0]
    calibrated = build(
        DATASET, {**cfg["dataset"], "materials": ["polystyrene"], "calibrated": task["store"]}
    ).load_spectra()[0]
    # the corrected windows overlap at their seams: the later window's overlapping points are gone
    assert 0 < raw.wavenumbers.size - calibrated.wavenumbers.size < 20
    assert np.all(np.diff(calibrated.wavenumbers) > 0)
