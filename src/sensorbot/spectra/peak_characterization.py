"""Peak characterization (seed §3.5.4.2): candidate peaks, their regions, Gaussian–Lorentzian fits (Eq. 3.1), R².

The seed's algorithm, step by step:

1. **Candidates.** A window of ``window_cm`` (default 9 cm⁻¹) slides across the spectrum; every time the
   position of the window maximum changes, it is recorded.
2. **Regions.** From each candidate walk left, then right, while the intensity does not rise; the two
   half-widths are clipped to the smaller one. A position recorded while the window slid along a slope has
   a half-width of zero on its rising side and is dropped here (it is no maximum). Peaks whose height (tip
   minus the lowest point of the region) is below ``min_height_fraction`` of the spectrum maximum (default
   1 %) are dropped as well.
3. **Fits.** Each peak region is fitted with the Gaussian–Lorentzian sum of Eq. 3.1,
   ``f(x) = r·a·exp(−ln2·((x−c)/w)²) + (1−r)·a/(1+((x−c)/w)²)`` — amplitude ``a``, centre ``c`` (cm⁻¹),
   half width at half maximum ``w`` (cm⁻¹; both terms fall to a/2 at c ± w), Gaussian ratio ``r`` — by
   maximising R² with the Nelder–Mead simplex (the seed's choice, scipy's implementation) or by bounded
   least squares (scipy's trust-region reflective). R² is reported for every peak.

Optional ``skew`` (the seed names it as the fix for skewed peaks): the width varies across the peak as
``w(x) = 2w / (1 + exp(s·(x−c)/w))`` (the asymmetric line shape of Stancik & Brauns 2008, Vib. Spectrosc.
47:66–69, with the skew ``s`` made dimensionless by ``w``); ``s = 0`` is Eq. 3.1.

The search is confined to the valid part of the axis, ``search_start_cm`` .. ``search_stop_cm``: below
~150 cm⁻¹ a Raman spectrum shows the edge of the laser-line (notch or edge) filter, whose slope leaves window
maxima that are no bands (RaMPP's axis starts at −27 cm⁻¹).

Nothing is silently lost: every recorded candidate is in :attr:`SpectrumPeaks.candidates` with the reason
it was kept or dropped; a spectrum without peaks, peaks whose regions collide, a region too short to fit,
a fit that does not converge and a poor fit (R² below ``min_r2``) are reported in the ``note`` column and
in :attr:`SpectrumPeaks.notes`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view
from scipy.optimize import least_squares, minimize

from sensorbot.registry import ANALYSIS
from sensorbot.registry.declare import Doc, Ge, Gt, Lt, Unit, declared
from sensorbot.spectra.model import SpectralSet

log = logging.getLogger(__name__)

LN2 = math.log(2.0)
FitMethod = Literal["nelder_mead", "least_squares"]
PEAK_COLUMNS = [
    "spectrum",
    "method",
    "candidate_cm",
    "centre_cm",
    "amplitude",
    "width_cm",
    "fwhm_cm",
    "gaussian_ratio",
    "skew",
    "r2",
    "height",
    "region_start_cm",
    "region_end_cm",
    "baseline_start",
    "baseline_end",
    "converged",
    "n_evaluations",
    "note",
]


def gaussian_lorentzian(x: np.ndarray, a: float, c: float, w: float, r: float, skew: float = 0.0) -> np.ndarray:
    """Seed Eq. 3.1 at wavenumbers ``x`` (cm⁻¹): amplitude ``a``, centre ``c``, HWHM ``w`` (cm⁻¹), ratio ``r``.

    ``skew`` ≠ 0 makes the width vary across the peak (see the module docs); ``skew = 0`` is Eq. 3.1 exactly.
    """
    x = np.asarray(x, dtype=float)
    width = w if skew == 0.0 else 2.0 * w / (1.0 + np.exp(np.clip(skew * (x - c) / w, -50.0, 50.0)))
    u2 = ((x - c) / width) ** 2
    return r * a * np.exp(-LN2 * u2) + (1.0 - r) * a / (1.0 + u2)


def window_points(wavenumbers: np.ndarray, window_cm: float) -> int:
    """Points in a sliding window of ``window_cm`` cm⁻¹ on this axis (median step), at least 2."""
    step = float(np.median(np.diff(wavenumbers)))
    return max(2, int(math.floor(window_cm / step + 1e-9)) + 1)


def recorded_maxima(y: np.ndarray, k: int) -> np.ndarray:
    """Indices recorded by the seed's sliding window: the window maximum each time its position changes."""
    p = y.shape[-1]
    if k >= p:
        return np.array([int(np.argmax(y))])
    positions = sliding_window_view(y, k).argmax(axis=-1) + np.arange(p - k + 1)
    changed = np.r_[True, positions[1:] != positions[:-1]]
    return np.unique(positions[changed])


def _run_lengths(ok: np.ndarray) -> np.ndarray:
    """For each index i, how many consecutive ``True`` values end at i (``ok[0]`` must be False)."""
    idx = np.arange(ok.shape[-1])
    last_false = np.maximum.accumulate(np.where(~ok, idx, 0), axis=-1)
    return idx - last_false


def descent_lengths(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steps one can walk left and right of every point while the intensity does not rise (seed §3.5.4.2)."""
    left_ok = np.r_[False, y[:-1] <= y[1:]]
    right_ok = np.r_[y[1:] <= y[:-1], False]
    return _run_lengths(left_ok), _run_lengths(right_ok[::-1])[::-1]


@dataclass
class SpectrumPeaks:
    """Peaks of one spectrum: ``peaks`` (one row per fitted peak and method, :data:`PEAK_COLUMNS`),
    ``candidates`` (every recorded window maximum: ``position_cm``, ``half_width_points``, ``height``,
    ``region_start_cm``, ``region_end_cm``, ``kept``, ``reason``) and ``notes`` (problems in words)."""

    name: str
    wavenumbers: np.ndarray
    intensities: np.ndarray
    peaks: pd.DataFrame
    candidates: pd.DataFrame
    notes: list[str] = field(default_factory=list)

    def model_curve(self, row: pd.Series) -> tuple[np.ndarray, np.ndarray]:
        """The fitted model of one ``peaks`` row over its region (wavenumbers, intensities incl. baseline)."""
        x = self.wavenumbers
        sel = (x >= row["region_start_cm"]) & (x <= row["region_end_cm"])
        xs = x[sel]
        base = np.interp(xs, [xs[0], xs[-1]], [row["baseline_start"], row["baseline_end"]])
        skew = 0.0 if pd.isna(row["skew"]) else float(row["skew"])
        curve = gaussian_lorentzian(
            xs, row["amplitude"], row["centre_cm"], row["width_cm"], row["gaussian_ratio"], skew
        )
        return xs, curve + base


@dataclass
class PeakResult:
    """Peak characterization of several spectra (group means or single spectra)."""

    spectra: list[SpectrumPeaks]

    def table(self) -> pd.DataFrame:
        """Every fitted peak of every spectrum, one table."""
        frames = [s.peaks for s in self.spectra if not s.peaks.empty]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=PEAK_COLUMNS)

    def get(self, name: str) -> SpectrumPeaks:
        for s in self.spectra:
            if s.name == name:
                return s
        raise KeyError(f"no peak characterization for {name!r}; have {[s.name for s in self.spectra]}")

    @property
    def notes(self) -> list[str]:
        return [f"{s.name}: {n}" for s in self.spectra for n in s.notes]


@ANALYSIS.register("peak_characterization")
@declared
class PeakCharacterization:
    """Find and fit the peaks of spectra (seed §3.5.4.2, Eq. 3.1); see the module docs for the algorithm.

    ``window_cm``: sliding-window width (cm⁻¹, seed 9); ``min_height_fraction``: smallest peak height as a
    fraction of the spectrum maximum (seed 0.01); ``method``: ``nelder_mead`` (seed), ``least_squares``
    (bounded), or ``both`` (one row per method); ``skew``: fit the extra skew parameter; ``baseline``:
    ``none`` fits Eq. 3.1 to the raw region (seed), ``linear`` first subtracts the line through the region
    ends; ``min_points``: regions with fewer points are not fitted (reported); ``target``: characterize the
    mean spectrum of every group (``group_means``) or every spectrum (``spectra``); ``max_iterations``: per
    fit and method; ``min_r2``: fits with a lower R² (or none) are listed as poor in the notes;
    ``search_start_cm`` / ``search_stop_cm``: the part of the axis searched for peaks (cm⁻¹; default from
    150 cm⁻¹, above the laser-line filter's edge; null = the axis end).
    """

    window_cm: Annotated[float, Gt(0), Unit("cm⁻¹"), Doc("sliding-window width")] = 9.0
    min_height_fraction: Annotated[float, Ge(0), Lt(1), Doc("smallest peak height over the spectrum maximum")] = 0.01
    method: Annotated[
        Literal["nelder_mead", "least_squares", "both"],
        Doc("nelder_mead (seed), least_squares (bounded) or both (one row per method)"),
    ] = "nelder_mead"
    skew: Annotated[bool, Doc("fit the extra skew parameter")] = False
    baseline: Annotated[
        Literal["none", "linear"],
        Doc("none: fit the raw region (seed); linear: subtract the line through the region ends"),
    ] = "none"
    min_points: Annotated[int, Ge(4), Unit("points"), Doc("fewest points of a fitted region; >= 5 with skew")] = 5
    target: Annotated[
        Literal["group_means", "spectra"], Doc("fit the group means, or every spectrum (slow for large sets)")
    ] = "group_means"
    max_iterations: Annotated[int, Ge(10), Doc("per fit and method")] = 4000
    min_r2: Annotated[float, Doc("fits with a lower R² are listed as poor")] = 0.9
    search_start_cm: Annotated[float | None, Unit("cm⁻¹"), Doc("start of the peak search; null = axis start")] = 150.0
    search_stop_cm: Annotated[float | None, Unit("cm⁻¹"), Doc("end of the peak search; null = axis end")] = None

    def check_relations(self) -> None:
        if self.skew and self.min_points < 5:
            raise ValueError(f"min_points must be >= 5 with skew (the model's parameters), got {self.min_points}")
        start, stop = self.search_start_cm, self.search_stop_cm
        if start is not None and stop is not None and stop <= start:
            raise ValueError(f"search_stop_cm ({stop}) must exceed search_start_cm ({start}) (cm^-1)")

    @property
    def methods(self) -> list[FitMethod]:
        return ["nelder_mead", "least_squares"] if self.method == "both" else [self.method]  # type: ignore[list-item]

    def analyse(self, data: SpectralSet) -> PeakResult:
        """Characterize every group mean (``target: group_means``) or every spectrum of ``data``."""
        if self.target == "group_means":
            items = [(g, np.nanmean(data.intensities[data.labels == g], axis=0)) for g in data.classes]
        else:
            names = data.metadata["name"].astype(str) if "name" in data.metadata.columns else None
            items = [
                (str(names.iloc[i]) if names is not None else f"spectrum {i}", data.intensities[i])
                for i in range(len(data))
            ]
        return PeakResult([self.characterize(data.wavenumbers, y, name) for name, y in items])

    def candidates(self, wavenumbers: np.ndarray, y: np.ndarray) -> pd.DataFrame:
        """Every recorded window maximum with its region, height and whether it is kept (steps 1–2)."""
        x = np.asarray(wavenumbers, dtype=float)
        idx = recorded_maxima(y, window_points(x, self.window_cm))
        left, right = descent_lengths(y)
        half = np.minimum(left[idx], right[idx])
        lo, hi = idx - half, idx + half
        # Regions may overlap (no reduceat); there are few of them, so a short loop is fine.
        lowest = np.array([y[a : b + 1].min() for a, b in zip(lo, hi, strict=True)]) if idx.size else np.array([])
        height = y[idx] - lowest
        limit = self.min_height_fraction * float(np.max(y))
        reason = np.full(idx.size, "kept", dtype=object)
        reason[height < limit] = f"height below {self.min_height_fraction:g} of the spectrum maximum"
        reason[2 * half + 1 < self.min_points] = f"region shorter than min_points={self.min_points}"
        reason[half == 0] = "not a maximum (the window slid along a slope)"
        start = -np.inf if self.search_start_cm is None else self.search_start_cm
        stop = np.inf if self.search_stop_cm is None else self.search_stop_cm
        outside = (x[idx] < start) | (x[idx] > stop)
        reason[outside] = f"outside the search range {start:g}..{stop:g} cm^-1 (peaks.search_start_cm/search_stop_cm)"
        return pd.DataFrame(
            {
                "index": idx,
                "position_cm": x[idx],
                "half_width_points": half,
                "height": height,
                "region_start_cm": x[lo],
                "region_end_cm": x[hi],
                "kept": reason == "kept",
                "reason": reason,
            }
        )

    def characterize(self, wavenumbers: np.ndarray, intensities: np.ndarray, name: str = "spectrum") -> SpectrumPeaks:
        """Find, delimit and fit the peaks of one spectrum (ascending cm⁻¹ axis)."""
        x = np.asarray(wavenumbers, dtype=float)
        y = np.asarray(intensities, dtype=float)
        empty = pd.DataFrame(columns=PEAK_COLUMNS)
        if y.shape != x.shape or y.size < 3:
            raise ValueError(f"{name}: need matching 1-D axis and intensities of ≥ 3 points, got {x.shape}, {y.shape}")
        if not np.all(np.isfinite(y)):
            note = "intensities contain NaN or inf (failed preprocessing?): no peaks characterized"
            return SpectrumPeaks(name, x, y, empty, pd.DataFrame(), [note])
        if np.ptp(y) == 0:
            return SpectrumPeaks(name, x, y, empty, pd.DataFrame(), ["constant spectrum: no peaks"])
        candidates = self.candidates(x, y)
        kept = candidates[candidates["kept"]].reset_index(drop=True)
        notes: list[str] = []
        if kept.empty:
            notes.append(
                f"no peaks found ({len(candidates)} window maxima recorded, none higher than "
                f"{self.min_height_fraction:g} of the maximum with a region of ≥ {self.min_points} points)"
            )
            return SpectrumPeaks(name, x, y, empty, candidates, notes)
        collide = _collisions(kept["region_start_cm"].to_numpy(), kept["region_end_cm"].to_numpy())
        rows = []
        for k, cand in kept.iterrows():
            note = ""
            if collide[k]:
                note = "region overlaps a neighbouring peak's region (fitted separately); "
            for method in self.methods:
                fit = self._fit(x, y, int(cand["index"]), int(cand["half_width_points"]), method)
                rows.append({"spectrum": name, "method": method, "candidate_cm": cand["position_cm"], **fit})
                rows[-1]["height"] = cand["height"]
                rows[-1]["note"] = (note + rows[-1]["note"]).strip("; ")
        peaks = pd.DataFrame(rows, columns=PEAK_COLUMNS)
        if collide.any():
            notes.append(f"{int(collide.sum())} peaks have regions that overlap a neighbour's")
        bad = peaks[~peaks["converged"].astype(bool)]
        if not bad.empty:
            notes.append(
                f"{len(bad)} fits did not converge: {', '.join(f'{c:.1f}' for c in bad['candidate_cm'])} cm^-1"
            )
        r2 = peaks["r2"].to_numpy(dtype=float)
        poor = peaks[peaks["converged"].astype(bool) & ~(r2 >= self.min_r2)]
        if not poor.empty:
            peaks.loc[poor.index, "note"] = [
                (f"{n}; " if n else "") + f"poor fit: R² {r:.2f} < {self.min_r2:g}"
                for n, r in zip(poor["note"], poor["r2"], strict=True)
            ]
            listed = ", ".join(
                f"{c:.1f} cm^-1 (R² {r:.2f})" for c, r in zip(poor["candidate_cm"], poor["r2"], strict=True)
            )
            notes.append(f"{len(poor)} poor fits, R² below peaks.min_r2={self.min_r2:g}: {listed}")
        return SpectrumPeaks(name, x, y, peaks, candidates, notes)

    def _fit(self, x: np.ndarray, y: np.ndarray, i: int, half: int, method: FitMethod) -> dict[str, float | str | bool]:
        xs, ys = x[i - half : i + half + 1], y[i - half : i + half + 1]
        if self.baseline == "linear":
            base_start, base_end = float(ys[0]), float(ys[-1])
        else:
            base_start = base_end = 0.0
        base = np.interp(xs, [xs[0], xs[-1]], [base_start, base_end])
        target = ys - base
        step = float(np.median(np.diff(xs)))
        a0 = max(float(target[half]), np.finfo(float).tiny)
        w0 = _initial_hwhm(target, half, step)
        c0 = float(xs[half])
        span = float(xs[-1] - xs[0])
        lower = np.array([0.0, xs[0], step / 4.0, 0.0, -3.0])
        upper = np.array([3.0 * a0, xs[-1], 2.0 * span, 1.0, 3.0])
        start = np.array([a0, c0, w0, 0.5, 0.0])
        scale = np.array([a0, w0, w0, 1.0, 1.0])
        n = 5 if self.skew else 4
        lower, upper, start, scale = lower[:n], upper[:n], start[:n], scale[:n]
        sst = float(np.sum((target - target.mean()) ** 2))

        def model(p: np.ndarray) -> np.ndarray:
            return gaussian_lorentzian(xs, *p)

        try:
            if method == "nelder_mead":
                p, converged, evaluations, message = self._nelder_mead(model, target, sst, start, scale, lower, upper)
            else:
                res = least_squares(
                    lambda p: model(p) - target,
                    start,
                    bounds=(lower, upper),
                    x_scale=scale,
                    max_nfev=self.max_iterations,
                    method="trf",
                )
                p, converged, evaluations, message = res.x, bool(res.status > 0), int(res.nfev), str(res.message)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            p, converged, evaluations, message = start, False, 0, f"fit failed: {exc}"
        residual = model(p) - target
        r2 = 1.0 - float(np.sum(residual**2)) / sst if sst > 0 else math.nan
        if not np.all(np.isfinite(residual)):
            converged, r2 = False, math.nan
        return {
            "centre_cm": float(p[1]),
            "amplitude": float(p[0]),
            "width_cm": float(p[2]),
            "fwhm_cm": 2.0 * float(p[2]),
            "gaussian_ratio": float(p[3]),
            "skew": float(p[4]) if self.skew else math.nan,
            "r2": r2,
            "region_start_cm": float(xs[0]),
            "region_end_cm": float(xs[-1]),
            "baseline_start": base_start,
            "baseline_end": base_end,
            "converged": converged,
            "n_evaluations": evaluations,
            "note": "" if converged else f"did not converge: {message}",
        }

    def _nelder_mead(
        self,
        model: object,
        target: np.ndarray,
        sst: float,
        start: np.ndarray,
        scale: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> tuple[np.ndarray, bool, int, str]:
        """Maximise R² (minimise 1 − R², as the seed) with Nelder–Mead in scaled coordinates.

        The parameters differ in scale by orders of magnitude (centre ~10³ cm⁻¹, ratio ~1), so the simplex
        works on ``p / scale`` from a simplex spanning ~20 % of each scale; one restart from the optimum
        guards against the simplex collapsing early, a known weakness of the method.
        """

        def objective(q: np.ndarray) -> float:
            residual = model(q * scale) - target  # type: ignore[operator]
            return float(np.sum(residual**2)) / sst if sst > 0 else float(np.sum(residual**2))

        q0 = start / scale
        bounds = list(zip(lower / scale, upper / scale, strict=True))
        evaluations, res = 0, None
        for _ in range(2):
            simplex = np.vstack([q0, q0 + np.diag(_simplex_steps(q0, bounds))])
            res = minimize(
                objective,
                q0,
                method="Nelder-Mead",
                bounds=bounds,
                options={
                    "initial_simplex": simplex,
                    "maxfev": self.max_iterations,
                    "maxiter": self.max_iterations,
                    "xatol": 1e-7,
                    "fatol": 1e-12,
                },
            )
            evaluations += int(res.nfev)
            q0 = res.x
        return res.x * scale, bool(res.success), evaluations, str(res.message)


def _simplex_steps(q0: np.ndarray, bounds: list[tuple[float, float]]) -> np.ndarray:
    """Initial simplex edge per coordinate: 0.2, pointing away from the nearer bound so it stays feasible."""
    steps = np.full(q0.size, 0.2)
    for j, (lo, hi) in enumerate(bounds):
        if q0[j] + steps[j] > hi:
            steps[j] = -min(0.2, q0[j] - lo) if q0[j] > lo else 0.5 * (hi - q0[j])
    return steps


def _initial_hwhm(target: np.ndarray, centre: int, step: float) -> float:
    """Half width at half maximum (cm⁻¹) counted from the tip, as the starting width of a fit."""
    half = target[centre] / 2.0
    above = target >= half
    left = centre - np.flatnonzero(~above[: centre + 1])[-1] if (~above[: centre + 1]).any() else centre + 1
    right_idx = np.flatnonzero(~above[centre:])
    right = right_idx[0] if right_idx.size else target.size - centre
    return max(step, 0.5 * (left + right - 1) * step)


def _collisions(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Which regions (sorted by position) overlap a neighbour by more than a shared end point."""
    order = np.argsort(start, kind="stable")
    s, e = start[order], end[order]
    overlap = np.zeros(s.size, dtype=bool)
    hit = s[1:] < e[:-1]
    overlap[1:] |= hit
    overlap[:-1] |= hit
    out = np.zeros_like(overlap)
    out[order] = overlap
    return out
