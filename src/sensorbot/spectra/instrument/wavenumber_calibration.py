"""Wavenumber (Raman shift) calibration from a Neon lamp and the silicon band.

A Raman spectrometer reports a shift axis computed from its pixel-to-wavelength model and its laser
wavelength; both drift, so the same band lands a few cm⁻¹ apart on different instruments and optical
paths. The standard remedy (ASTM E2529; Bocklitz et al., Anal. Chim. Acta 2015; the CHARISMA protocol
that ramanchada2 implements) has two parts, implemented here:

1. **Neon lamp** (its emission lines are atomic constants: NIST Atomic Spectra Database, air
   wavelengths, ``data/instrument/neon_lines_nist_asd.tsv``). Each line at λ nm appears at the
   shift ``10⁷/λ_laser − 10⁷/λ`` cm⁻¹ (nominal laser wavelength of the instrument). The lamp spectrum's
   lines are located to sub-point precision (a Gaussian plus a linear background fitted by
   :func:`scipy.optimize.curve_fit` over ``± fit_half_width`` cm⁻¹ around each maximum that
   :func:`scipy.signal.find_peaks` finds above the SNIP background of pybaselines); a global offset is
   found first (the offset in ``± max_offset`` cm⁻¹ that matches the most lines within
   ``match_tolerance``), then every found line is paired with the nearest reference line and a
   polynomial ``correction(x)`` of ``poly_order`` (axis mapped to [−1, 1]) is fitted to
   ``reference − measured`` with iterative rejection of pairs off by more than ``reject_sigma`` robust
   standard deviations. The polynomial's domain is the range of the matched lines; beyond it the
   correction continues along its tangent, since a polynomial bends away past its last line (a 532 nm
   lamp has one or two lines below ~1440 cm⁻¹, a filtered lamp spectrum none below the filter edge).
   The calibrated axis is ``x + correction(x)`` — the instrument's own axis in, the true shift out,
   for any spectrum of that instrument whatever its export range.
2. **Silicon** (its first-order phonon band at ``silicon_shift`` = 520.45 cm⁻¹): the residual zero
   error, mostly the laser wavelength's, is a constant in shift. The band of every silicon spectrum is
   fitted (Lorentzian plus linear background) on the Neon-corrected axis; the median of
   ``520.45 − position`` is added (over the silicon spectra of every optical path of the laser when the
   instrument calibration pools them, :mod:`sensorbot.spectra.instrument.instruments`).

Bad standards are errors that name the file: a saturated lamp (a flat top of ``saturation_points``
points within 0.1 % of the maximum), too few lines (``min_lines``), or fewer than ``min_matched_fraction``
of the ten strongest lines found matching Neon (wrong laser wavelength, or not a Neon spectrum).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.polynomial import polynomial as P
from pybaselines import Baseline
from pydantic import ConfigDict
from pydantic.dataclasses import dataclass as pydantic_dataclass
from scipy.optimize import curve_fit
from scipy.signal import find_peaks

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.instrument.stored import StoredCalibrationStep

SILICON_SHIFT = 520.45  # cm^-1, first-order optical phonon of crystalline silicon at room temperature


class StandardError(ValueError):
    """A calibration standard that cannot be used (names the file and what is wrong)."""


def neon_lines() -> pd.DataFrame:
    """The Neon line table: ``wavelength_nm`` (air) and ``relative_intensity`` (NIST ASD)."""
    path = resources.files("sensorbot") / "data" / "instrument" / "neon_lines_nist_asd.tsv"
    return pd.read_csv(str(path), sep="\t", comment="#")


def shift_of_wavelength(laser_nm: float, wavelength_nm: np.ndarray) -> np.ndarray:
    """Raman shift (cm⁻¹) at which light of ``wavelength_nm`` appears for a laser of ``laser_nm``."""
    return 1e7 / laser_nm - 1e7 / np.asarray(wavelength_nm, dtype=float)


def scaled(x: np.ndarray, domain: tuple[float, float]) -> np.ndarray:
    """``x`` mapped affinely so that ``domain`` becomes [−1, 1]."""
    lo, hi = domain
    return -1.0 + 2.0 * (np.asarray(x, dtype=float) - lo) / (hi - lo)


def correction(x: np.ndarray, domain: tuple[float, float], coefficients: Sequence[float]) -> np.ndarray:
    """The Neon polynomial's correction (cm⁻¹) at ``x``: the polynomial inside ``domain``, its tangent beyond."""
    t = scaled(x, domain)
    inside = np.clip(t, -1.0, 1.0)
    slope = P.polyval(inside, P.polyder(coefficients)) if len(coefficients) > 1 else 0.0
    return P.polyval(inside, coefficients) + slope * (t - inside)


def _gaussian_line(x: np.ndarray, a: float, c: float, s: float, b0: float, b1: float) -> np.ndarray:
    return a * np.exp(-0.5 * ((x - c) / s) ** 2) + b0 + b1 * (x - c)


def _lorentzian_line(x: np.ndarray, a: float, c: float, w: float, b0: float, b1: float) -> np.ndarray:
    return a / (1.0 + ((x - c) / w) ** 2) + b0 + b1 * (x - c)


def fit_line(
    x: np.ndarray, y: np.ndarray, centre: float, half_width: float, shape: str = "gaussian"
) -> tuple[float, float]:
    """Sub-point position (cm⁻¹) and height of one line near ``centre``; ``(nan, nan)`` if the fit fails.

    The model (Gaussian or Lorentzian, plus a linear background) is fitted over ``centre ± half_width``;
    a fit whose centre leaves that window is rejected. The window spans at least 3.5 points each side at
    the local point spacing (a spectrograph's step in cm⁻¹ changes along the detector, by a factor of 2 on
    the 785 nm instruments of the ramanchada2 data).
    """
    near = int(np.searchsorted(x, centre))
    half_width = max(half_width, 3.5 * float(np.median(np.diff(x[max(near - 5, 0) : near + 6]))))
    window = (x >= centre - half_width) & (x <= centre + half_width)
    if np.count_nonzero(window) < 6:
        return float("nan"), float("nan")
    xs, ys = x[window], y[window]
    i = int(np.argmax(ys))
    step = float(np.median(np.diff(xs)))
    model = _gaussian_line if shape == "gaussian" else _lorentzian_line
    start = [ys[i] - ys.min(), xs[i], 2 * step, float(ys.min()), 0.0]
    try:
        p, _ = curve_fit(model, xs, ys, p0=start, maxfev=4000)
    except (RuntimeError, ValueError):
        return float("nan"), float("nan")
    if not (xs[0] < p[1] < xs[-1]) or p[0] <= 0:
        return float("nan"), float("nan")
    return float(p[1]), float(p[0])


def check_not_saturated(y: np.ndarray, what: str, points: int, rtol: float = 1e-3) -> None:
    """Refuse a spectrum whose maximum is a flat top of ``points`` or more points within ``rtol`` of it
    (detector saturation). Narrow lines never have such a top; for broad spectra pass ``rtol=0``."""
    top = y >= y.max() - rtol * abs(y.max())
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, top.astype(int), 0])))[::2]
    if runs.size and runs.max() >= points:
        raise StandardError(
            f"{what}: saturated: {int(runs.max())} consecutive points at the maximum ({y.max():.6g} counts); "
            "use a shorter exposure of the standard"
        )


def detect_lines(x: np.ndarray, y: np.ndarray, prominence: float, half_width: float) -> np.ndarray:
    """``(k, 2)``: position and height of every line above ``prominence`` × the tallest (SNIP background removed)."""
    step = float(np.median(np.diff(x)))
    background = Baseline(x_data=x, assume_sorted=True).snip(y, max_half_window=max(3, int(40 / step)))[0]
    signal = y - background
    index, _ = find_peaks(signal, prominence=prominence * float(np.max(signal)))
    fits = [fit_line(x, signal, float(x[i]), half_width) for i in index]
    lines = np.array([f for f in fits if np.isfinite(f[0])]).reshape(-1, 2)
    return lines[np.argsort(lines[:, 0])]


@pydantic_dataclass(config=ConfigDict(extra="forbid"))
class WavenumberSettings:
    """Parameters of the Neon + silicon fit (module docs; cm⁻¹ unless stated)."""

    poly_order: int = 2  # 532 nm lamps have one or two lines below ~1440 cm^-1: higher orders bend there
    max_offset: float = 20.0
    match_tolerance: float = 2.0
    reject_sigma: float = 3.0
    fit_half_width: float = 6.0
    prominence: float = 0.003
    min_lines: int = 6
    min_matched_fraction: float = 0.5
    saturation_points: int = 3
    silicon_shift: float = SILICON_SHIFT
    silicon_window: float = 25.0


@dataclass
class WavenumberCalibration:
    """A fitted instrument axis correction: ``calibrated = x + poly(t(x)) + silicon_offset``.

    ``t`` maps ``domain`` (the range of the matched Neon lines, cm⁻¹) to [−1, 1]; ``coefficients`` are
    the polynomial's, lowest order first; outside the domain the correction is continued linearly.
    ``lines`` is the table of matched lines (measured position, reference wavelength and shift, fitted
    position, residual); ``silicon`` the silicon positions found.
    """

    instrument: str
    laser_nm: float
    domain: tuple[float, float]
    coefficients: list[float]
    silicon_offset: float = 0.0
    neon_file: str = ""
    silicon_files: list[str] = field(default_factory=list)
    lines: list[dict[str, float]] = field(default_factory=list)
    silicon: list[dict[str, Any]] = field(default_factory=list)

    def neon_only(self, x: np.ndarray) -> np.ndarray:
        """``x`` corrected by the Neon polynomial alone (no silicon offset)."""
        return x + correction(x, self.domain, self.coefficients)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """The calibrated shift (cm⁻¹) of the instrument's axis values ``x``."""
        return self.neon_only(np.asarray(x, dtype=float)) + self.silicon_offset

    @property
    def rms_residual(self) -> float:
        used = [row["residual"] for row in self.lines if row.get("used", True)]
        return float(np.sqrt(np.mean(np.square(used)))) if used else float("nan")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WavenumberCalibration:
        data = dict(data)
        data["domain"] = tuple(data["domain"])
        return cls(**data)

    @classmethod
    def load(cls, path: Path | str) -> WavenumberCalibration:
        return cls.from_dict(json.loads(Path(path).read_text()))


def fit_neon(
    x: np.ndarray, y: np.ndarray, laser_nm: float, settings: WavenumberSettings, what: str
) -> tuple[list[float], tuple[float, float], pd.DataFrame]:
    """The Neon part: polynomial coefficients, domain and the matched-line table (module docs, step 1)."""
    check_not_saturated(y, what, settings.saturation_points)
    table = neon_lines()
    reference = shift_of_wavelength(laser_nm, table["wavelength_nm"].to_numpy())
    inside = (reference > x[0] + settings.fit_half_width) & (reference < x[-1] - settings.fit_half_width)
    reference, wavelengths = reference[inside], table["wavelength_nm"].to_numpy()[inside]
    found = detect_lines(x, y, settings.prominence, settings.fit_half_width)
    if found.shape[0] < settings.min_lines or reference.size < settings.min_lines:
        raise StandardError(
            f"{what}: {found.shape[0]} lines found in the spectrum and {reference.size} Neon lines expected in "
            f"{x[0]:.0f}..{x[-1]:.0f} cm^-1 at {laser_nm:g} nm; need at least {settings.min_lines} of each "
            "(is it a Neon lamp spectrum?)"
        )
    offsets = np.arange(-settings.max_offset, settings.max_offset + 1e-9, settings.match_tolerance / 8)
    distance = np.abs(found[:, 0][None, :, None] - (reference[None, None, :] + offsets[:, None, None])).min(axis=2)
    counts = (distance < settings.match_tolerance / 2).sum(axis=1)
    offset = float(offsets[int(np.argmax(counts))])
    lo, hi = float(x[0]), float(x[-1])
    coefficients = np.zeros(settings.poly_order + 1)
    coefficients[0] = -offset  # found ≈ reference + offset
    used = np.zeros(found.shape[0], dtype=bool)
    for _ in range(10):
        predicted = found[:, 0] + correction(found[:, 0], (lo, hi), coefficients)
        gap = np.abs(predicted[:, None] - reference[None, :])
        nearest = np.argmin(gap, axis=1)
        paired = gap[np.arange(found.shape[0]), nearest] < settings.match_tolerance
        residual = reference[nearest] - predicted
        if used.any():
            scale = 1.4826 * np.median(np.abs(residual[used])) + 1e-3
            paired &= np.abs(residual) < settings.reject_sigma * max(scale, 0.05)
        if paired.sum() <= settings.poly_order + 1:
            break
        lo, hi = float(found[paired, 0].min()), float(found[paired, 0].max())
        coefficients = np.polynomial.polynomial.polyfit(
            scaled(found[paired, 0], (lo, hi)), reference[nearest[paired]] - found[paired, 0], settings.poly_order
        )
        if np.array_equal(paired, used):
            break
        used = paired
    strong = np.argsort(found[:, 1])[::-1][: max(settings.min_lines, 10)]
    matched_fraction = used[strong].mean()
    if used.sum() < settings.min_lines or matched_fraction < settings.min_matched_fraction:
        raise StandardError(
            f"{what}: {int(used.sum())} lines match Neon lines at {laser_nm:g} nm, {int(used[strong].sum())} of the "
            f"{strong.size} strongest found (need {settings.min_lines} and {settings.min_matched_fraction:.0%}); "
            "is the laser wavelength right and is this a Neon lamp spectrum?"
        )
    fitted = found[:, 0] + correction(found[:, 0], (lo, hi), coefficients)
    lines = pd.DataFrame(
        {
            "measured": found[:, 0],
            "height": found[:, 1],
            "reference_nm": wavelengths[nearest],
            "reference_shift": reference[nearest],
            "calibrated": fitted,
            "residual": reference[nearest] - fitted,
            "used": used,
        }
    )
    return [float(c) for c in coefficients], (lo, hi), lines


def calibrate_wavenumber(
    neon: tuple[np.ndarray, np.ndarray, str],
    laser_nm: float,
    silicon: list[tuple[np.ndarray, np.ndarray, str]],
    settings: WavenumberSettings | None = None,
    instrument: str = "",
) -> WavenumberCalibration:
    """Fit an instrument's calibration from its Neon spectrum ``(x, y, file)`` and silicon spectra."""
    settings = settings or WavenumberSettings()
    x, y, name = neon
    x, y = np.asarray(x, float), np.asarray(y, float)
    coefficients, domain, lines = fit_neon(x, y, laser_nm, settings, name)
    calibration = WavenumberCalibration(
        instrument,
        float(laser_nm),
        domain,
        coefficients,
        0.0,
        name,
        [s[2] for s in silicon],
        lines.to_dict(orient="records"),
    )
    return zero_on_silicon(calibration, silicon, settings)


def zero_on_silicon(
    calibration: WavenumberCalibration,
    silicon: list[tuple[np.ndarray, np.ndarray, str]],
    settings: WavenumberSettings | None = None,
) -> WavenumberCalibration:
    """A copy of ``calibration`` whose zero puts the silicon band of ``silicon`` at ``silicon_shift`` (step 2)."""
    settings = settings or WavenumberSettings()
    found = []
    for sx, sy, sname in silicon:
        axis = calibration.neon_only(np.asarray(sx, float))
        near = np.abs(axis - settings.silicon_shift) < settings.silicon_window
        if np.count_nonzero(near) < 6:
            raise StandardError(f"{sname}: the silicon spectrum does not cover {settings.silicon_shift} cm^-1")
        centre = float(axis[near][np.argmax(np.asarray(sy, float)[near])])
        position, height = fit_line(axis, np.asarray(sy, float), centre, settings.silicon_window / 2, "lorentzian")
        if not np.isfinite(position):
            raise StandardError(f"{sname}: no silicon band found near {settings.silicon_shift} cm^-1")
        found.append({"file": sname, "position": position, "height": height})
    offset = float(settings.silicon_shift - np.median([f["position"] for f in found])) if found else 0.0
    return replace(calibration, silicon_offset=offset, silicon=found, silicon_files=[s[2] for s in silicon])


@PREPROCESS.register("wavenumber_calibration")
@declared
class WavenumberCalibrationStep(StoredCalibrationStep):
    """Replace the axis by its calibrated shift, from a calibration file of the ``instrument_calibration``
    experiment (``<group>.wavenumber.json``); intensities unchanged. All spectra of the batch must come
    from that instrument."""

    stored = WavenumberCalibration

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        axis = self.calibration_.apply(wavenumbers)
        if np.any(np.diff(axis) <= 0):
            raise ValueError(f"wavenumber_calibration: the calibration in {self.file} does not keep the axis ascending")
        return X.copy(), axis
