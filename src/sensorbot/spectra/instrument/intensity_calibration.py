"""Relative intensity calibration with the NIST Raman intensity standards SRM 2241 (785 nm) and SRM 2242a (532 nm).

An instrument's response (optics, grating, detector quantum efficiency) weights every shift
differently, so band-height ratios differ between instruments. NIST's standards are glasses whose
luminescence under the stated laser has a certified relative spectral shape ``R(ν̃)`` (Choquette et al.,
Appl. Spectrosc. 61, 117, 2007; certificates https://tsapps.nist.gov/srmext/certificates/2241.pdf and
.../2242a.pdf): SRM 2241 a fifth-order polynomial in the shift, valid 200–3500 cm⁻¹; SRM 2242a
``H·exp(−ln2/(ln ρ)² · ln((ν̃−x0)(ρ²−1)/(wρ) + 1)²) + m ν̃ + b``, valid 150–4000 cm⁻¹. The coefficients
are in ``data/instrument/nist_srm_response.json``.

The correction curve is ``K(ν̃) = R(ν̃) / S(ν̃)``, with ``S`` the standard's measured spectrum on its
wavenumber-calibrated axis, ``dark`` counts subtracted (B&W Tek exports are dark-subtracted already:
``dark: 0``) and smoothed (median filter against spikes, then Savitzky–Golay over ``smooth_cm``), and
``K`` scaled to median 1 over the certified range (where the measured response exceeds 1 % of its peak:
detector edges and filter cut-offs are left out). A spectrum is corrected as ``y · K`` on the part
of its axis inside the certified and measured range (the rest is cropped). Bad standards are errors
naming the file: a laser wavelength more than ``laser_tolerance_nm`` from the certificate's, a
saturated spectrum (``saturation_points`` identical maximum values), a measured response that is not
positive over most of the range, or a standard recorded with another point spacing than the acquisitions
it is to correct (``lamp_spacing``, the Neon spectrum of its group): more than ``max_spacing_ratio`` apart,
it was taken with another grating or detector setting, whose response differs (on the ramanchada2 Horiba
785 nm, optical path 03's NIST spectrum has 1024 points at 3.04 cm⁻¹, its Neon and polystyrene 10257
points at 0.22 cm⁻¹).
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as P
from pydantic import ConfigDict, with_config
from pydantic.dataclasses import dataclass as pydantic_dataclass
from scipy.signal import medfilt, savgol_filter

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.instrument.stored import StoredCalibrationStep, read_stored
from sensorbot.spectra.instrument.wavenumber_calibration import StandardError, check_not_saturated


@cache
def certificates() -> dict[str, Any]:
    """The certified response curves (``SRM2241``, ``SRM2242a``) as stored in the package data."""
    path = resources.files("sensorbot") / "data" / "instrument" / "nist_srm_response.json"
    return {k: v for k, v in json.loads(path.read_text()).items() if not k.startswith("_")}


def certified_response(srm: str, shift: np.ndarray) -> np.ndarray:
    """The certified relative response of ``srm`` at Raman shifts ``shift`` (cm⁻¹; NaN outside its range)."""
    table = certificates()
    if srm not in table:
        raise ValueError(f"unknown intensity standard {srm!r}; known: {', '.join(table)}")
    cert = table[srm]
    x = np.asarray(shift, dtype=float)
    if cert["form"] == "polynomial":
        y = P.polyval(x, cert["coefficients"])
    else:
        p = cert["parameters"]
        rho = p["rho"]
        with np.errstate(invalid="ignore", divide="ignore"):
            arg = np.log((x - p["x0"]) * (rho**2 - 1) / (p["w"] * rho) + 1)
            y = p["H"] * np.exp(-np.log(2) / np.log(rho) ** 2 * arg**2) + p["m"] * x + p["b"]
    lo, hi = cert["range_cm1"]
    return np.where((x >= lo) & (x <= hi), y, np.nan)


def standard_for_laser(laser_nm: float) -> str:
    """The SRM certified for the laser closest to ``laser_nm``."""
    return min(certificates(), key=lambda k: abs(certificates()[k]["laser_nm"] - laser_nm))


@pydantic_dataclass(config=ConfigDict(extra="forbid"))
class IntensitySettings:
    """Parameters of the SRM correction (module docs)."""

    dark: float = 0.0
    smooth_cm: float = 60.0
    median_points: int = 5
    laser_tolerance_nm: float = 3.0
    saturation_points: int = 3
    max_spacing_ratio: float = 1.3


@with_config(ConfigDict(extra="forbid"))
@dataclass
class IntensityCalibration:
    """A correction curve ``K`` on ``shift`` (cm⁻¹, calibrated axis) for one instrument: at least two points,
    ``shift`` increasing, ``K`` finite and positive. ``wavenumber_digest`` (set when stored beside one) is the
    :func:`stored.digest` of the wavenumber calibration file whose axis ``shift`` is on; ``None``: the
    instrument's own axis."""

    instrument: str
    srm: str
    laser_nm: float
    shift: list[float]
    correction: list[float]
    srm_file: str = ""
    wavenumber_digest: str | None = None

    def __post_init__(self) -> None:
        shift, k = np.asarray(self.shift, dtype=float), np.asarray(self.correction, dtype=float)
        if shift.size < 2 or shift.shape != k.shape:
            raise ValueError(f"shift and correction: {shift.size} and {k.size} values; need as many, at least 2")
        if not (np.all(np.isfinite(shift)) and np.all(np.diff(shift) > 0)):
            raise ValueError("shift: not a finite increasing axis (cm^-1)")
        if not (np.all(np.isfinite(k)) and np.all(k > 0)):
            raise ValueError("correction: not finite and positive at every shift")
        if self.wavenumber_digest is not None and not re.fullmatch(r"[0-9a-f]{64}", self.wavenumber_digest):
            raise ValueError(f"wavenumber_digest: {self.wavenumber_digest!r} is not a SHA-256 in hex")

    def apply(self, wavenumbers: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(axis, X · K)`` on the part of ``wavenumbers`` inside the curve's range (cropped outside)."""
        shift = np.asarray(self.shift)
        inside = (wavenumbers >= shift[0]) & (wavenumbers <= shift[-1])
        if not inside.any():
            raise ValueError(
                f"intensity calibration of {self.instrument}: no point of the axis "
                f"({wavenumbers[0]:.0f}..{wavenumbers[-1]:.0f} cm^-1) lies in its range {shift[0]:.0f}..{shift[-1]:.0f}"
            )
        factor = np.interp(wavenumbers[inside], shift, self.correction)
        return wavenumbers[inside], np.asarray(X, dtype=float)[..., inside] * factor

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def load(cls, path: Path | str) -> IntensityCalibration:
        """The calibration a file written by :meth:`to_json` holds (validated: :func:`stored.read_stored`)."""
        return read_stored(cls, path)


def smooth_standard(axis: np.ndarray, y: np.ndarray, settings: IntensitySettings) -> np.ndarray:
    """A broad standard's measured counts on ``axis`` (cm⁻¹, ascending): ``dark`` subtracted, a median filter
    of ``median_points`` against spikes, then a quadratic Savitzky–Golay filter over ``smooth_cm``."""
    step = float(np.median(np.diff(axis)))
    window = max(5, int(settings.smooth_cm / step) | 1)
    measured = medfilt(np.asarray(y, float) - settings.dark, settings.median_points)
    return savgol_filter(measured, min(window, measured.size - (1 - measured.size % 2)), 2)


def calibrate_intensity(
    axis: np.ndarray,
    y: np.ndarray,
    laser_nm: float,
    what: str,
    srm: str | None = None,
    settings: IntensitySettings | None = None,
    instrument: str = "",
    spacing: float | None = None,
    lamp_spacing: float | None = None,
) -> IntensityCalibration:
    """The correction curve from an SRM spectrum ``y`` on its wavenumber-calibrated ``axis`` (cm⁻¹).
    ``spacing`` and ``lamp_spacing`` are the median point spacings (cm⁻¹) of the standard's and of its
    group's Neon spectrum as recorded; when both are given they must agree (module docs)."""
    settings = settings or IntensitySettings()
    if (
        spacing
        and lamp_spacing
        and max(spacing, lamp_spacing) > settings.max_spacing_ratio * min(spacing, lamp_spacing)
    ):
        raise StandardError(
            f"{what}: recorded at {spacing:.3g} cm^-1 per point, the Neon spectrum that calibrates its group at "
            f"{lamp_spacing:.3g}: another grating or detector setting, whose response this standard does not "
            f"measure (max_spacing_ratio {settings.max_spacing_ratio:g})"
        )
    srm = srm or standard_for_laser(laser_nm)
    certified_laser = certificates()[srm]["laser_nm"]
    if abs(certified_laser - laser_nm) > settings.laser_tolerance_nm:
        raise StandardError(
            f"{what}: {srm} is certified for {certified_laser} nm excitation, but the spectrum was taken at "
            f"{laser_nm:g} nm"
        )
    axis, y = np.asarray(axis, float), np.asarray(y, float)
    check_not_saturated(y, what, settings.saturation_points, rtol=0.0)  # a broad curve: identical maxima only
    response = certified_response(srm, axis)
    inside = np.isfinite(response)
    if np.count_nonzero(inside) < 10:
        raise StandardError(f"{what}: the spectrum does not overlap the certified range of {srm}")
    measured = smooth_standard(axis, y, settings)
    # Detector edges and filter cut-offs respond with ~nothing: use the longest run above 1 % of the peak.
    usable = inside & (measured > 0.01 * np.max(measured[inside]))
    edges = np.flatnonzero(np.diff(np.r_[0, usable.astype(int), 0]))
    starts, stops = edges[::2], edges[1::2]
    longest = int(np.argmax(stops - starts)) if starts.size else -1
    if longest < 0 or stops[longest] - starts[longest] < 0.5 * np.count_nonzero(inside):
        raise StandardError(
            f"{what}: the measured {srm} response is positive over less than half of "
            f"{axis[inside][0]:.0f}..{axis[inside][-1]:.0f} cm^-1 (dark level {settings.dark:g} too high, or not an "
            "SRM spectrum)"
        )
    run = slice(starts[longest], stops[longest])
    k = response[run] / measured[run]
    k /= np.median(k)
    return IntensityCalibration(instrument, srm, float(laser_nm), axis[run].tolist(), k.tolist(), what)


@PREPROCESS.register("intensity_calibration")
@declared
class IntensityCalibrationStep(StoredCalibrationStep):
    """Multiply by an SRM correction curve from the ``instrument_calibration`` experiment
    (``<instrument>.intensity.json``); the axis is cropped to the curve's range. The axis must already be
    wavenumber-calibrated (``wavenumber_calibration`` before this step)."""

    stored = IntensityCalibration

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        axis, out = self.calibration_.apply(wavenumbers, X)
        return out, axis
