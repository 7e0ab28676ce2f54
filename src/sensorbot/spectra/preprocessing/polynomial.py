"""Polynomial background estimation: modpoly, imodpoly, adaptive minmax (plain, weighted), region background.

**Adaptive minmax** (Cao et al. 2007, seed §3.5.3, ref. [69]) as the reference MATLAB implementation
does it (``../shared/data/adaptive_minmax_reference``; reproduced to ~1e-10 of the spectrum's range):

1. *Modified polynomial fit* of order n: least-squares fit ``f`` of a working copy ``w`` (initially the
   spectrum ``y``), then ``w = min(y, f)`` (the minimum with the *original* spectrum, not with the
   previous working copy), repeated until the number of points with ``y < f`` has been the same for
   ``stable_iterations`` (10) iterations, or ``max_iter`` (200). The *constrained* fit resets the first
   and last point of ``w`` to ``y`` before every fit.
2. FS ratio (fluorescence to signal) from the order-``fs_order`` (4) unconstrained fit:
   ``FS = (max f − min f) / (max(y − f) − min(y − f))``.
3. Order from FS: below the thresholds 0.2, 0.75, 8.5, 55, 240 → orders 1, 2, 3, 4, 5, else 6.
4. Four fits, orders {n, n+1} × {unconstrained, constrained}; the background is their point-wise maximum.
5. The step subtracts it and clips negative values to 0 (``scale_to_unit`` also scales to 0..1 as the
   reference does; the seed chain leaves that to ``normalize_minmax``).

The plain fits run in a compiled kernel (:mod:`sensorbot.spectra.preprocessing._minmax`): the same
iteration in coefficient space of one nested orthonormal basis, evaluating per iteration only the points
whose side of the fit can change, all four fits of a spectrum in one call, chunks of spectra in threads.

The **weighted** variant (seed §3.5.3: "weights certain points to reduce the likelihood of the
estimated background having a higher intensity than the spectrum") repeats, in each fit after the
first, the points where the previous fit lay above the spectrum ``round(f · p)`` extra times (``p``
points, rounded half away from zero). The fraction ``f`` is 3 % and doubles after every fit that
leaves that set of points unchanged; a fit that changes it sets ``f`` back to 3 % (the shared README's
"1 %" start does not fit the reference). Fits after the 50th repeat the points at least
``round(0.1 · p)`` times (``max(f, 10 %)``; the doubling goes on from the unraised ``f``). The iteration
ends after a fit whose set equals the one before while its own ``f`` exceeds 50 % (so the last fit of
a settled set repeats its points ``round(0.96 p)`` times), besides the count rule and ``max_iter`` of
the plain fit. This schedule was recovered by forensics on the reference backgrounds (each is the
point-wise maximum of four polynomials, recovered by least squares where each dominates); it
reproduces all 12 reference fits to ~1e-10 of the range (ac08, mg-1 and sc06 backgrounds 1.1e-10,
3.1e-10, 9.4e-11). Only ac08's order-4 constrained fit runs past 50 iterations (56) and so shows
the 10 % floor; the README says the weights are raised again after 100 and 150 iterations, which no
reference fit reaches, so those raises are not known and not applied (the floor stays 10 %).

**modpoly / imodpoly** (Lieber & Mahadevan-Jansen 2003; Gan et al. 2006; Zhao et al. 2007) follow
pybaselines' definitions and stopping rules (relative change of the baseline, resp. of the residual
standard deviation, below ``tol``), batched.

**region_background** (seed §3.5.3: "select a range where the background subtraction will be performed
again") reruns adaptive minmax inside ``[start, stop]`` cm⁻¹ and replaces that range by the spectrum
minus the new background.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.spectra.preprocessing._polyfit import (
    CHUNK,
    basis,
    count_rows,
    resolve_jobs,
    retire_rows,
    run_chunked,
)
from sensorbot.spectra.preprocessing.base import PreprocessStep, flat_rows

FS_THRESHOLDS = (0.2, 0.75, 8.5, 55.0, 240.0)
FS_ORDERS = (1, 2, 3, 4, 5, 6)

# Weighted variant: the points where the fit lies above the spectrum count 1 + round(f·p) times in the
# next fit (p points); f starts at WEIGHT_START, doubles while that set of points stays the same and
# falls back to WEIGHT_START when it changes; the iteration ends when the set stayed the same after a
# fit with f > WEIGHT_STOP. Fits after the WEIGHT_FLOOR_AFTER-th use at least WEIGHT_FLOOR (the doubling
# itself goes on from the unfloored f).
WEIGHT_START = 0.03
WEIGHT_STOP = 0.5
WEIGHT_FLOOR_AFTER = 50
WEIGHT_FLOOR = 0.10


def minmax_fits(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    order: int,
    constrained: bool,
    *,
    weighted: bool = False,
    max_iter: int = 200,
    stable_iterations: int = 10,
    n_jobs: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """The reference's modified polynomial fits of every row of ``Y``; returns ``(fits, iterations)``.

    ``fits`` ``(n, p)``: the last fit of each spectrum; ``iterations`` ``(n,)``: fits done. See the
    module docs for the iteration and stopping rule. ``weighted``: points where the previous fit lay
    above the spectrum count ``1 + round(f · p)`` times in the next fit; the fraction ``f`` starts at
    ``WEIGHT_START``, doubles whenever that set of points is the same as after the fit before and
    otherwise falls back to ``WEIGHT_START``; fits after the ``WEIGHT_FLOOR_AFTER``-th use
    ``max(f, WEIGHT_FLOOR)``; the iteration also ends when the set stayed the same after a fit with
    ``f > WEIGHT_STOP``.
    """
    n = Y.shape[0]
    if weighted:
        return _weighted_fits(Y, wavenumbers, order, constrained, max_iter, stable_iterations, n_jobs)
    fits = np.full(Y.shape, -np.inf)
    ks = np.full((n, 1), order + 1, dtype=np.int64)
    pinned = np.full((n, 1), constrained)
    iterations = _max_of_fits(Y, wavenumbers, ks, pinned, fits, max_iter, stable_iterations, n_jobs)
    return fits, iterations[:, 0]


def _max_of_fits(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    ks: np.ndarray,
    constrained: np.ndarray,
    out: np.ndarray,
    max_iter: int,
    stable_iterations: int,
    n_jobs: int,
    basis_order: int | None = None,
) -> np.ndarray:
    """``out[i] = max(out[i], plain fits of row i)``: fit ``s`` of row ``i`` has ``ks[i, s]`` basis
    functions (order + 1; ≤ 0: none) and pinned end points where ``constrained[i, s]``. Returns the
    iterations ``(n, n_fits)``. All orders share one nested orthonormal basis: the first ``k`` columns
    of the QR factor of the Vandermonde matrix of ``basis_order`` (default: the highest order in ``ks``)
    span the polynomials of order ``k − 1``. A fixed ``basis_order`` makes a row's result independent
    of the other rows in the batch.
    """
    from sensorbot.spectra.preprocessing._minmax import max_of_fits

    n, p = Y.shape
    iterations = np.zeros(ks.shape, dtype=np.int64)
    if n == 0 or not (ks > 0).any():
        return iterations
    B = basis(wavenumbers, int(ks.max()) - 1 if basis_order is None else basis_order)
    inv_norm = np.ascontiguousarray(1.0 / np.sqrt(np.cumsum(B.Q**2, axis=1).T))
    QT = np.zeros((max(8, B.order + 1), p))  # the fused kernels read 4 or 8 rows
    QT[: B.order + 1] = B.QT
    Y = np.ascontiguousarray(Y, dtype=np.float64)
    ks = np.ascontiguousarray(ks, dtype=np.int64)
    constrained = np.ascontiguousarray(constrained, dtype=np.bool_)

    def work(rows: slice) -> None:
        max_of_fits(
            Y, B.Q, QT, inv_norm, ks, constrained, max_iter, stable_iterations, out, iterations, rows.start, rows.stop
        )

    run_chunked(work, n, n_jobs, chunk=max(1, min(CHUNK, -(-n // (4 * resolve_jobs(n_jobs))))))
    return iterations


def _weighted_fits(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    order: int,
    constrained: bool,
    max_iter: int,
    stable_iterations: int,
    n_jobs: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The weighted variant's fits (see :func:`minmax_fits`), batched numpy with per-spectrum weights."""
    n, p = Y.shape
    B = basis(wavenumbers, order)
    fits = np.empty_like(Y)
    iterations = np.zeros(n, dtype=np.int64)
    if n == 0:
        return fits, iterations

    def work(rows: slice) -> None:
        y = Y[rows]
        m = y.shape[0]
        active = np.arange(m)
        w = y.copy()
        history = np.full((m, stable_iterations), -1, dtype=np.int32)
        above = np.zeros(y.shape, dtype=bool)
        frac = np.full(m, WEIGHT_START)
        for it in range(max_iter):
            if constrained:
                w[:, 0] = y[:, 0]
                w[:, -1] = y[:, -1]
            if it == 0:
                f = B.fit(w)
                same = np.zeros(active.size, dtype=bool)
            else:
                applied = np.maximum(frac, WEIGHT_FLOOR) if it >= WEIGHT_FLOOR_AFTER else frac
                # Repeat counts rounded half away from zero (MATLAB's round).
                repeats = np.floor(applied * p + 0.5)
                f = B.fit_weighted(w, 1.0 + repeats[:, None] * above)
            new_above = f > y
            counts = count_rows(new_above)
            history[:, it % stable_iterations] = counts
            np.minimum(y, f, out=w)
            if it > 0:
                same = (new_above == above).all(axis=1)
            done = same & (frac > WEIGHT_STOP)
            if it + 1 >= stable_iterations:
                done |= (history == counts[:, None]).all(axis=1)
            if it == max_iter - 1:
                done[:] = True
            frac = np.where(same, 2.0 * frac, WEIGHT_START)
            above = new_above
            if done.any():
                left = retire_rows(done, active, rows.start, f, fits, iterations, it, (y, w, history, above, frac))
                if left is None:
                    break
                active, (y, w, history, above, frac) = left

    run_chunked(work, n, n_jobs)
    return fits, iterations


def fs_order(fs: np.ndarray, thresholds: tuple[float, ...], orders: tuple[int, ...]) -> np.ndarray:
    """Polynomial order per FS ratio: ``orders[i]`` for the first threshold ``FS < thresholds[i]``."""
    return np.asarray(orders)[np.searchsorted(np.asarray(thresholds), fs, side="right")]


@dataclass
class AdaptiveMinmaxResult:
    """Background ``(n, p)``, FS ratio and chosen order per spectrum, and the rows that failed."""

    background: np.ndarray
    fs_ratio: np.ndarray
    order: np.ndarray
    failures: dict[int, str]


def adaptive_minmax(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    *,
    weighted: bool = False,
    fs_fit_order: int = 4,
    thresholds: tuple[float, ...] = FS_THRESHOLDS,
    orders: tuple[int, ...] = FS_ORDERS,
    max_iter: int = 200,
    stable_iterations: int = 10,
    n_jobs: int = 1,
) -> AdaptiveMinmaxResult:
    """Adaptive minmax backgrounds of every row of ``Y`` (finite values, ascending axis in cm⁻¹).

    A constant spectrum has no FS ratio (0/0) and fails (NaN background, reason in ``failures``); a
    spectrum that is itself a polynomial of order ≤ ``fs_fit_order`` has FS = inf and gets the
    highest order.
    """
    n, p = Y.shape
    kw = {"max_iter": max_iter, "stable_iterations": stable_iterations, "n_jobs": n_jobs}
    background = np.full((n, p), np.nan)
    fs = np.full(n, np.nan)
    chosen = np.zeros(n, dtype=np.int64)
    failures: dict[int, str] = {}
    span = np.ptp(Y, axis=1) if p else np.zeros(n)
    ok = ~flat_rows(Y)
    for i in np.flatnonzero(~ok):
        failures[int(i)] = "constant spectrum: the fluorescence-to-signal ratio is 0/0"
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return AdaptiveMinmaxResult(background, fs, chosen, failures)
    Yk = Y[idx] if idx.size < n else Y
    # One basis for every fit of the call: a spectrum's result does not depend on its batch.
    top = max(max(orders) + 1, fs_fit_order)
    f_fs = np.full(Yk.shape, -np.inf)
    fs_ks = np.full((Yk.shape[0], 1), fs_fit_order + 1)
    _max_of_fits(Yk, wavenumbers, fs_ks, np.zeros(fs_ks.shape, bool), f_fs, max_iter, stable_iterations, n_jobs, top)
    resid = np.ptp(Yk - f_fs, axis=1)
    # A residual at rounding level (the spectrum is the polynomial) counts as no signal at all.
    flat = resid <= 1e-12 * span[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(flat, np.inf, np.ptp(f_fs, axis=1) / np.where(flat, 1.0, resid))
    order = fs_order(ratio, thresholds, orders)
    if weighted:
        bg = np.full(Yk.shape, -np.inf)
        for o in np.unique(order):
            rows = np.flatnonzero(order == o)
            for oo in (int(o), int(o) + 1):
                for constrained in (False, True):
                    fit, _ = minmax_fits(Yk[rows], wavenumbers, oo, constrained, weighted=True, **kw)
                    bg[rows] = np.maximum(bg[rows], fit)
    else:
        # All four fits of a spectrum in one pass over the batch; the FS fit is one of them when its
        # order is n or n + 1: it starts the maximum instead of being fitted again.
        reuse = (order == fs_fit_order) | (order + 1 == fs_fit_order)
        bg = np.where(reuse[:, None], f_fs, -np.inf)
        ks = np.stack([order + 1, order + 1, order + 2, order + 2], axis=1)
        constrained = np.tile([False, True, False, True], (order.size, 1))
        ks[:, 0] = np.where(order == fs_fit_order, 0, ks[:, 0])
        ks[:, 2] = np.where(order + 1 == fs_fit_order, 0, ks[:, 2])
        _max_of_fits(Yk, wavenumbers, ks, constrained, bg, max_iter, stable_iterations, n_jobs, top)
    background[idx] = bg
    fs[idx] = ratio
    chosen[idx] = order
    return AdaptiveMinmaxResult(background, fs, chosen, failures)


class _BackgroundStep(PreprocessStep):
    """Common output handling of background-subtraction steps."""

    def _subtract(self, X: np.ndarray, background: np.ndarray) -> np.ndarray:
        out = X - background
        if self.clip_negative:
            np.maximum(out, 0.0, out=out)
        return out


@PREPROCESS.register("adaptive_minmax")
class AdaptiveMinmax(_BackgroundStep):
    """Adaptive minmax background subtraction (Cao et al. 2007), plain or weighted; see module docs.

    After ``transform`` the fitted ``background_`` ``(n, p)``, ``fs_ratio_`` and ``order_`` of every
    spectrum of the batch are available (NaN / 0 for failed spectra).
    """

    per_spectrum = ("background_", "fs_ratio_", "order_")

    def __init__(
        self,
        variant: Literal["plain", "weighted"] = "plain",
        fs_fit_order: int = 4,
        fs_thresholds: list[float] = list(FS_THRESHOLDS),  # noqa: B006 - never mutated; shown by sensorbot-list
        orders: list[int] = list(FS_ORDERS),  # noqa: B006
        max_iter: int = 200,
        stable_iterations: int = 10,
        clip_negative: bool = True,
        scale_to_unit: bool = False,
        n_jobs: int = -1,
    ) -> None:
        self.variant = variant
        self.fs_fit_order = fs_fit_order
        self.fs_thresholds = fs_thresholds
        self.orders = orders
        self.max_iter = max_iter
        self.stable_iterations = stable_iterations
        self.clip_negative = clip_negative
        self.scale_to_unit = scale_to_unit
        self.n_jobs = n_jobs
        if len(orders) != len(fs_thresholds) + 1:
            raise ValueError(
                f"orders needs one entry more than fs_thresholds (one order per FS interval), got "
                f"{len(orders)} orders for {len(fs_thresholds)} thresholds"
            )
        if list(fs_thresholds) != sorted(fs_thresholds):
            raise ValueError(f"fs_thresholds must be ascending, got {fs_thresholds}")
        if min(orders) < 0 or fs_fit_order < 0:
            raise ValueError("polynomial orders must be >= 0")
        if max_iter < 1 or stable_iterations < 1:
            raise ValueError("max_iter and stable_iterations must be >= 1")

    def min_points(self) -> int:
        return max(max(self.orders) + 1, self.fs_fit_order) + 2

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        result = adaptive_minmax(
            X,
            wavenumbers,
            weighted=self.variant == "weighted",
            fs_fit_order=self.fs_fit_order,
            thresholds=tuple(self.fs_thresholds),
            orders=tuple(self.orders),
            max_iter=self.max_iter,
            stable_iterations=self.stable_iterations,
            n_jobs=self.n_jobs,
        )
        failures.update(result.failures)
        self.background_ = result.background
        self.fs_ratio_ = result.fs_ratio
        self.order_ = result.order
        out = self._subtract(X, result.background)
        if self.scale_to_unit:
            out = _scale_rows(out, failures)
        return out, wavenumbers


def _scale_rows(X: np.ndarray, failures: dict[int, str]) -> np.ndarray:
    lo = X.min(axis=1, keepdims=True)
    span = X.max(axis=1, keepdims=True) - lo
    for i in np.flatnonzero(flat_rows(X) & np.isfinite(span[:, 0])):
        failures.setdefault(int(i), "nothing left after background subtraction (constant result)")
    span = np.where(span > 0, span, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (X - lo) / span


@PREPROCESS.register("region_background")
class RegionBackground(_BackgroundStep):
    """Redo the adaptive minmax background subtraction inside ``[start, stop]`` cm⁻¹ only.

    The points outside the range are unchanged; inside, the spectrum minus the background fitted to
    that range alone (negative values clipped to 0 unless ``clip_negative`` is false).
    """

    per_spectrum = ("background_", "fs_ratio_", "order_")

    def __init__(
        self,
        start: float,
        stop: float,
        variant: Literal["plain", "weighted"] = "plain",
        clip_negative: bool = True,
        n_jobs: int = -1,
    ) -> None:
        self.start = start
        self.stop = stop
        self.variant = variant
        self.clip_negative = clip_negative
        self.n_jobs = n_jobs
        if not stop > start:
            raise ValueError(f"stop ({stop} cm^-1) must be greater than start ({start} cm^-1)")

    def _region(self, wavenumbers: np.ndarray) -> np.ndarray:
        sel = (wavenumbers >= self.start) & (wavenumbers <= self.stop)
        if np.count_nonzero(sel) < 10:
            raise ValueError(
                f"region_background: {np.count_nonzero(sel)} points of the axis "
                f"({wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1) lie in [{self.start:g}, {self.stop:g}] "
                "cm^-1; the range needs at least 10"
            )
        return sel

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        sel = self._region(wavenumbers)
        result = adaptive_minmax(
            np.ascontiguousarray(X[:, sel]),
            wavenumbers[sel],
            weighted=self.variant == "weighted",
            n_jobs=self.n_jobs,
        )
        failures.update({i: f"in [{self.start:g}, {self.stop:g}] cm^-1: {r}" for i, r in result.failures.items()})
        out = X.copy()
        out[:, sel] = self._subtract(X[:, sel], result.background)
        self.background_ = np.full(X.shape, np.nan)
        self.background_[:, sel] = result.background
        self.fs_ratio_ = result.fs_ratio
        self.order_ = result.order
        return out, wavenumbers


def _relative_change(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """pybaselines' ``relative_difference`` per row: ‖new − old‖ / max(‖old‖, tiny)."""
    return np.linalg.norm(new - old, axis=-1) / np.maximum(np.linalg.norm(old, axis=-1), np.finfo(float).tiny)


def modpoly_fits(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    order: int,
    *,
    tol: float = 1e-3,
    max_iter: int = 250,
    use_original: bool = False,
    mask_initial_peaks: bool = False,
    improved: bool = False,
    num_std: float = 1.0,
    n_jobs: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """modpoly (``improved=False``) or imodpoly baselines of every row, as pybaselines defines them.

    Returns ``(baselines, iterations)``. modpoly stops when the baseline's relative change is below
    ``tol``; imodpoly clips to ``baseline + num_std·σ`` (σ the residual standard deviation) and stops
    when σ's relative change is below ``tol``. ``mask_initial_peaks`` gives zero weight to points above
    the first fit plus σ.
    """
    n, p = Y.shape
    B = basis(wavenumbers, order)
    out = np.empty_like(Y)
    iterations = np.zeros(n, dtype=np.int64)
    if n == 0:
        return out, iterations

    def work(rows: slice) -> None:
        y = Y[rows]
        active = np.arange(y.shape[0])
        f = B.fit(y)
        dev = np.std(y - f, axis=1)
        weights = None
        if mask_initial_peaks:
            weights = (f + dev[:, None] >= y).astype(np.float64)
        w = y
        for it in range(max_iter):
            base = f + num_std * dev[:, None] if improved else f
            w = np.minimum(y if use_original else w, base)
            f_new = B.fit(w) if weights is None else B.fit_weighted(w, weights)
            if improved:
                new_dev = np.std(w - f_new, axis=1)
                change = np.abs(dev - new_dev) / np.maximum(np.abs(new_dev), np.finfo(float).tiny)
            else:
                change = _relative_change(f, f_new)
            f = f_new
            done = change < tol
            if it == max_iter - 1:
                done[:] = True
            if improved:
                dev = np.where(done, dev, new_dev)
            if done.any():
                left = retire_rows(done, active, rows.start, f, out, iterations, it, (y, w, f, dev, weights))
                if left is None:
                    break
                active, (y, w, f, dev, weights) = left

    run_chunked(work, n, n_jobs)
    return out, iterations


@PREPROCESS.register("modpoly")
class ModPoly(_BackgroundStep):
    """Modified polynomial background (Lieber & Mahadevan-Jansen 2003), pybaselines' definition, batched."""

    per_spectrum = ("background_",)

    def __init__(
        self,
        order: int = 2,
        tol: float = 1e-3,
        max_iter: int = 250,
        use_original: bool = False,
        mask_initial_peaks: bool = False,
        clip_negative: bool = True,
        n_jobs: int = -1,
    ) -> None:
        self.order = order
        self.tol = tol
        self.max_iter = max_iter
        self.use_original = use_original
        self.mask_initial_peaks = mask_initial_peaks
        self.clip_negative = clip_negative
        self.n_jobs = n_jobs
        if order < 0:
            raise ValueError(f"order must be >= 0, got {order}")
        if tol <= 0 or max_iter < 1:
            raise ValueError("tol must be > 0 and max_iter >= 1")

    def min_points(self) -> int:
        return self.order + 2

    def _fits(self, X: np.ndarray, wavenumbers: np.ndarray) -> np.ndarray:
        fits, _ = modpoly_fits(
            X,
            wavenumbers,
            self.order,
            tol=self.tol,
            max_iter=self.max_iter,
            use_original=self.use_original,
            mask_initial_peaks=self.mask_initial_peaks,
            n_jobs=self.n_jobs,
        )
        return fits

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        self.background_ = self._fits(X, wavenumbers)
        return self._subtract(X, self.background_), wavenumbers


@PREPROCESS.register("imodpoly")
class IModPoly(ModPoly):
    """Improved modpoly (Zhao et al. 2007): clip at baseline + ``num_std``·σ; pybaselines' definition."""

    def __init__(
        self,
        order: int = 2,
        tol: float = 1e-3,
        max_iter: int = 250,
        use_original: bool = False,
        mask_initial_peaks: bool = True,
        num_std: float = 1.0,
        clip_negative: bool = True,
        n_jobs: int = -1,
    ) -> None:
        super().__init__(order, tol, max_iter, use_original, mask_initial_peaks, clip_negative, n_jobs)
        self.num_std = num_std
        if num_std < 0:
            raise ValueError(f"num_std must be >= 0, got {num_std}")

    def _fits(self, X: np.ndarray, wavenumbers: np.ndarray) -> np.ndarray:
        fits, _ = modpoly_fits(
            X,
            wavenumbers,
            self.order,
            tol=self.tol,
            max_iter=self.max_iter,
            use_original=self.use_original,
            mask_initial_peaks=self.mask_initial_peaks,
            improved=True,
            num_std=self.num_std,
            n_jobs=self.n_jobs,
        )
        return fits
