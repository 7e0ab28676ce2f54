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

   **Stitched spectra.** A spectrum taken in several detector windows (the grating moved between them,
   as Horiba's multi-window acquisitions do) carries each window's own error: the Neon residuals of one
   polynomial jump at the seams (up to 1.5 cm⁻¹ on the 633 nm Horiba of the ramanchada2 data). The seams
   are found on the axis itself (:func:`find_seams`: the point spacing jumps), and each window gets its
   own polynomial of ``window_order`` through its matched lines (at least ``window_order + 2`` of them;
   fewer: the global polynomial shifted onto them; none: the global polynomial), fitted inside the same
   pairing and rejection loop. With ``windows: auto`` the model whose leave-one-line-out RMS over the
   Neon lines is smaller is kept, so the standard alone decides. A spectrum whose own axis has no seams
   gets the global polynomial; where corrected windows overlap, the later window's overlapping points
   are dropped so that the axis ascends (:meth:`WavenumberCalibration.calibrate`).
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
from typing import Literal

import numpy as np
import pandas as pd
from numpy.polynomial import polynomial as P
from pybaselines import Baseline
from pydantic import ConfigDict, with_config
from pydantic.dataclasses import dataclass as pydantic_dataclass
from scipy.ndimage import median_filter
from scipy.optimize import curve_fit
from scipy.signal import find_peaks
from typing_extensions import TypedDict

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.instrument.stored import StoredCalibrationStep, read_stored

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


def written_steps(x: np.ndarray) -> np.ndarray:
    """Per axis value, the decimal step it was written with (0.01 for ``1144.32``, 0.001 for ``988.739``; 0
    beyond 1e-6): exports that keep six significant digits change it along the axis."""
    x = np.asarray(x, dtype=float)
    step = np.zeros_like(x)
    for digits in range(6, -1, -1):
        scaled_x = x * 10.0**digits
        step[np.abs(scaled_x - np.round(scaled_x)) < 1e-3] = 10.0**-digits
    return step


def find_seams(x: np.ndarray, step_change: float) -> list[float]:
    """Axis values (cm⁻¹) between the detector windows of a stitched spectrum (a multi-window acquisition):
    where a point spacing departs from its 11-point running median, or the median spacing of the 5 steps after
    a point from that of the 5 before it, by more than ``step_change`` of the spacing and by more than 2.5 of
    the nearby values' rounding step. A window's own spacing changes smoothly; flagged steps less than 6
    apart are one seam, placed at the middle of its most irregular step."""
    x = np.asarray(x, dtype=float)
    dx = np.diff(x)
    local = median_filter(dx, size=11, mode="nearest")
    # the median: a value that happens to end in zeros (1016.00) looks written more coarsely than it was
    written = median_filter(written_steps(x), size=11, mode="nearest")
    limit = np.maximum(step_change * local, 2.5 * np.maximum(written[:-1], written[1:]))
    fives = np.lib.stride_tricks.sliding_window_view(np.pad(dx, 5, mode="edge"), 5)
    level = np.abs(np.median(fives[6 : 6 + dx.size], axis=1) - np.median(fives[: dx.size], axis=1))
    jumps = np.flatnonzero((np.abs(dx - local) > limit) | (level > limit))
    jumps = jumps[(jumps >= 5) & (jumps < dx.size - 5)]  # the padded medians at the axis' ends are no evidence
    if jumps.size == 0:
        return []
    runs = np.split(jumps, np.flatnonzero(np.diff(jumps) > 5) + 1)
    # the seam is the run's most irregular step (the join of two windows); a bare change of spacing keeps the
    # 5-step medians apart over a few steps, whose middle one is the join
    odd = (np.abs(dx - local) + level) / limit
    seams = [run[odd[run] >= 0.999 * odd[run].max()] for run in runs]
    return [float((x[i] + x[i + 1]) / 2) for i in (ties[ties.size // 2] for ties in seams)]


def fit_polynomial(measured: np.ndarray, reference: np.ndarray, order: int) -> tuple[tuple[float, float], list[float]]:
    """Domain (the lines' range) and coefficients of the polynomial ``reference − measured`` in ``scaled``."""
    domain = (float(measured.min()), float(measured.max()))
    return domain, [float(c) for c in P.polyfit(scaled(measured, domain), reference - measured, order)]


def leave_one_line_out(
    measured: np.ndarray, reference: np.ndarray, seams: Sequence[float], order: int, window_order: int
) -> float:
    """RMS (cm⁻¹) of each matched line's miss when the curve (one polynomial, or with ``seams`` the windows'
    own curves of :func:`fit_windows`) is fitted without it; NaN with too few lines. The Neon lines alone
    choose the model this way, so the choice never sees the spectra it is applied to."""
    misses = []
    for i in range(measured.size):
        m, r = np.delete(measured, i), np.delete(reference, i)
        if m.size <= order + 1:
            return float("nan")
        domain, coefficients = fit_polynomial(m, r, order)
        windows = fit_windows(m, r, seams, domain, coefficients, window_order) if seams else []
        curve = WavenumberCalibration("", 0.0, domain, coefficients, windows=windows)
        misses.append(reference[i] - curve.neon_only(measured[i : i + 1])[0])
    return float(np.sqrt(np.mean(np.square(misses)))) if misses else float("nan")


def fit_windows(
    measured: np.ndarray,
    reference: np.ndarray,
    seams: Sequence[float],
    domain: tuple[float, float],
    coefficients: Sequence[float],
    order: int,
) -> list[DetectorWindow]:
    """One correction per detector window between ``seams`` from the matched lines inside it: a polynomial of
    ``order`` when the window holds at least ``order + 2`` lines, else the global polynomial shifted onto its
    one or more lines; a window without lines keeps the global polynomial (and gets no entry)."""
    edges = [-np.inf, *seams, np.inf]
    windows = []
    for start, stop in zip(edges[:-1], edges[1:], strict=True):
        inside = (measured >= start) & (measured < stop)
        m, r = measured[inside], reference[inside]
        if m.size == 0:
            continue
        if m.size >= order + 2 and np.ptp(m) > 0:
            own, fitted = fit_polynomial(m, r, order)
            entry = {"domain": list(own), "coefficients": fitted, "lines": int(m.size)}
        else:
            shift = float(np.mean(r - m - correction(m, domain, coefficients)))
            shifted = [float(coefficients[0]) + shift, *map(float, coefficients[1:])]
            entry = {"domain": list(domain), "coefficients": shifted, "lines": int(m.size)}
        # open ends are None, not ±inf, so that the stored calibration is strict JSON
        ends = {
            "start": float(start) if np.isfinite(start) else None,
            "stop": float(stop) if np.isfinite(stop) else None,
        }
        windows.append(ends | entry)
    return windows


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
    windows: Literal["auto", "always", "never"] = "auto"  # per-window curves of stitched spectra (module docs)
    window_order: int = 1
    seam_step_change: float = 0.02


@with_config(ConfigDict(extra="forbid"))
class DetectorWindow(TypedDict):
    """One detector window's own correction (module docs, stitched spectra): its ``start``/``stop`` on the
    instrument axis (cm⁻¹, ``None``: open), its polynomial's ``domain`` and ``coefficients``, its line count."""

    start: float | None
    stop: float | None
    domain: tuple[float, float]
    coefficients: list[float]
    lines: int


@with_config(ConfigDict(extra="forbid"))
class SiliconBand(TypedDict):
    """The silicon band found in one spectrum: its ``file``, ``position`` (cm⁻¹, Neon-corrected) and height."""

    file: str
    position: float
    height: float


def check_curve(where: str, domain: Sequence[float], coefficients: Sequence[float]) -> None:
    """A correction polynomial must have an increasing finite domain and finite coefficients (ValueError)."""
    if not (np.all(np.isfinite(domain)) and domain[0] < domain[1]):
        raise ValueError(f"{where}domain: {list(domain)} is not an increasing range of shifts (cm^-1)")
    if not coefficients or not np.all(np.isfinite(coefficients)):
        raise ValueError(f"{where}coefficients: {list(coefficients)} are not finite polynomial coefficients")


@with_config(ConfigDict(extra="forbid"))
@dataclass
class WavenumberCalibration:
    """A fitted instrument axis correction: ``calibrated = x + poly(t(x)) + silicon_offset``.

    ``t`` maps ``domain`` (the range of the matched Neon lines, cm⁻¹) to [−1, 1]; ``coefficients`` are
    the polynomial's, lowest order first; outside the domain the correction is continued linearly.
    ``lines`` is the table of matched lines (measured position, reference wavelength and shift, fitted
    position, residual); ``silicon`` the silicon positions found. ``windows`` (stitched spectra, module
    docs) are the detector windows' own curves: ``start``/``stop`` on the instrument axis (``None``: open),
    their ``domain``, ``coefficients`` and number of ``lines``; ``loo_rms`` the leave-one-line-out RMS
    (cm⁻¹) of the ``global`` and ``windows`` models that chose between them; ``seam_step_change`` how a
    spectrum's own seams are found when the calibration is applied.
    """

    instrument: str
    laser_nm: float
    domain: tuple[float, float]
    coefficients: list[float]
    silicon_offset: float = 0.0
    neon_file: str = ""
    silicon_files: list[str] = field(default_factory=list)
    lines: list[dict[str, float | bool]] = field(default_factory=list)
    silicon: list[SiliconBand] = field(default_factory=list)
    windows: list[DetectorWindow] = field(default_factory=list)
    loo_rms: dict[str, float] = field(default_factory=dict)
    seam_step_change: float = 0.02

    def __post_init__(self) -> None:
        check_curve("", self.domain, self.coefficients)
        if not np.isfinite(self.silicon_offset):
            raise ValueError(f"silicon_offset: {self.silicon_offset} is not a finite shift (cm^-1)")
        for i, window in enumerate(self.windows):
            check_curve(f"windows.{i}.", window["domain"], window["coefficients"])
            start, stop = window["start"], window["stop"]
            if start is not None and stop is not None and not start < stop:
                raise ValueError(f"windows.{i}: start {start} is not below stop {stop} (cm^-1)")

    def neon_only(self, x: np.ndarray, windows: bool = True) -> np.ndarray:
        """``x`` corrected by the Neon curve alone (no silicon offset): with ``windows``, each detector
        window's own curve inside it and the global polynomial elsewhere; else the global polynomial."""
        x = np.asarray(x, dtype=float)
        corrected = x + correction(x, self.domain, self.coefficients)
        for w in self.windows if windows else ():
            start = -np.inf if w["start"] is None else w["start"]
            stop = np.inf if w["stop"] is None else w["stop"]
            inside = (x >= start) & (x < stop)
            corrected[inside] = x[inside] + correction(x[inside], tuple(w["domain"]), w["coefficients"])
        return corrected

    def stitched(self, x: np.ndarray) -> bool:
        """Whether the window curves apply to an axis ``x``: it has seams itself (a single-window acquisition
        of the same instrument, e.g. through another port, gets the global polynomial)."""
        return bool(self.windows) and bool(find_seams(x, self.seam_step_change))

    def apply(self, x: np.ndarray) -> np.ndarray:
        """The calibrated shift (cm⁻¹) of the instrument's axis values ``x`` (a whole spectrum's axis)."""
        x = np.asarray(x, dtype=float)
        return self.neon_only(x, self.stitched(x)) + self.silicon_offset

    def calibrate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The calibrated axis of ``x`` and which of its points to keep: at a seam where the later window's
        first points now fall at or below the earlier window's last (the windows overlap once each is
        corrected), the later window's overlapping points are dropped, so that the axis ascends."""
        axis = self.apply(x)
        keep = axis > np.maximum.accumulate(np.r_[-np.inf, axis[:-1]])
        return axis, keep

    def calibrate_spectrum(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One spectrum's calibrated axis and intensities, the points :meth:`calibrate` drops left out."""
        axis, keep = self.calibrate(x)
        return axis[keep], np.asarray(y)[keep]

    @property
    def rms_residual(self) -> float:
        used = [row["residual"] for row in self.lines if row.get("used", True)]
        return float(np.sqrt(np.mean(np.square(used)))) if used else float("nan")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def load(cls, path: Path | str) -> WavenumberCalibration:
        """The calibration a file written by :meth:`to_json` holds (validated: :func:`stored.read_stored`)."""
        return read_stored(cls, path)


def starting_offset(measured: np.ndarray, reference: np.ndarray, settings: WavenumberSettings) -> list[float]:
    """The constant correction (as polynomial coefficients) that pairs the most of ``measured`` with reference
    lines within half of ``match_tolerance``, searched over ``± max_offset`` cm⁻¹."""
    offsets = np.arange(-settings.max_offset, settings.max_offset + 1e-9, settings.match_tolerance / 8)
    distance = np.abs(measured[None, :, None] - (reference[None, None, :] + offsets[:, None, None])).min(axis=2)
    counts = (distance < settings.match_tolerance / 2).sum(axis=1)
    coefficients = [0.0] * (settings.poly_order + 1)
    coefficients[0] = -float(offsets[int(np.argmax(counts))])  # measured ≈ reference + offset
    return coefficients


def match_lines(
    found: np.ndarray,
    reference: np.ndarray,
    start: WavenumberCalibration,
    seams: Sequence[float],
    settings: WavenumberSettings,
) -> tuple[WavenumberCalibration, np.ndarray, np.ndarray]:
    """The fitted Neon curve, which found lines it used and each found line's nearest reference line: from
    the curve ``start``, every found line is paired with the nearest reference line within
    ``match_tolerance``, the curve (one polynomial, with ``seams`` also the windows' own) is fitted to the
    pairs and pairs off by more than ``reject_sigma`` robust standard deviations are dropped, until the
    pairs stop changing (module docs, step 1)."""
    curve = start
    used = np.zeros(found.shape[0], dtype=bool)
    nearest = np.zeros(found.shape[0], dtype=int)
    for _ in range(10):
        predicted = curve.neon_only(found[:, 0])
        gap = np.abs(predicted[:, None] - reference[None, :])
        nearest = np.argmin(gap, axis=1)
        paired = gap[np.arange(found.shape[0]), nearest] < settings.match_tolerance
        residual = reference[nearest] - predicted
        if used.any():
            scale = 1.4826 * np.median(np.abs(residual[used])) + 1e-3
            paired &= np.abs(residual) < settings.reject_sigma * max(scale, 0.05)
        if paired.sum() <= settings.poly_order + 1:
            break
        m, r = found[paired, 0], reference[nearest[paired]]
        domain, fitted = fit_polynomial(m, r, settings.poly_order)
        windows = fit_windows(m, r, seams, domain, fitted, settings.window_order) if seams else []
        curve = WavenumberCalibration("", 0.0, domain, fitted, windows=windows)
        if np.array_equal(paired, used):
            break
        used = paired
    return curve, used, nearest


def fit_neon(
    x: np.ndarray, y: np.ndarray, laser_nm: float, settings: WavenumberSettings, what: str
) -> tuple[list[float], tuple[float, float], pd.DataFrame, list[DetectorWindow], dict[str, float]]:
    """The Neon part: polynomial coefficients, domain, the matched-line table, the detector windows' own
    corrections and the leave-one-line-out RMS of both models (module docs, step 1)."""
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
    extent = (float(x[0]), float(x[-1]))
    start = WavenumberCalibration("", laser_nm, extent, starting_offset(found[:, 0], reference, settings))
    models = {"global": match_lines(found, reference, start, [], settings)}
    seams = find_seams(x, settings.seam_step_change) if settings.windows != "never" else []
    if seams:
        # the windows refine the global pairing: a grating repositioned between windows moves by far less
        # than the lines' spacing, and a window's lines that pair better far off are a lamp artefact
        models["windows"] = match_lines(found, reference, start, seams, settings)
    loo = {"global": float("nan"), "windows": float("nan")}
    for name, (_, used, nearest) in models.items():
        loo[name] = leave_one_line_out(
            found[used, 0],
            reference[nearest[used]],
            seams if name == "windows" else [],
            settings.poly_order,
            settings.window_order,
        )
    chosen = "windows" if seams and (settings.windows == "always" or loo["windows"] < loo["global"]) else "global"
    curve, used, nearest = models[chosen]
    strong = np.argsort(found[:, 1])[::-1][: max(settings.min_lines, 10)]
    matched_fraction = used[strong].mean()
    if used.sum() < settings.min_lines or matched_fraction < settings.min_matched_fraction:
        raise StandardError(
            f"{what}: {int(used.sum())} lines match Neon lines at {laser_nm:g} nm, {int(used[strong].sum())} of the "
            f"{strong.size} strongest found (need {settings.min_lines} and {settings.min_matched_fraction:.0%}); "
            "is the laser wavelength right and is this a Neon lamp spectrum?"
        )
    fitted = curve.neon_only(found[:, 0])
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
    return curve.coefficients, curve.domain, lines, curve.windows, loo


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
    coefficients, domain, lines, windows, loo = fit_neon(x, y, laser_nm, settings, name)
    calibration = WavenumberCalibration(
        instrument,
        float(laser_nm),
        domain,
        coefficients,
        0.0,
        name,
        [s[2] for s in silicon],
        lines.to_dict(orient="records"),
        windows=windows,
        loo_rms=loo,
        seam_step_change=settings.seam_step_change,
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
        sx = np.asarray(sx, float)
        axis = calibration.neon_only(sx, calibration.stitched(sx))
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
        axis, keep = self.calibration_.calibrate(wavenumbers)
        if not keep.all() and not self.calibration_.stitched(wavenumbers):
            raise ValueError(f"wavenumber_calibration: the calibration in {self.file} does not keep the axis ascending")
        return X[:, keep], axis[keep]
