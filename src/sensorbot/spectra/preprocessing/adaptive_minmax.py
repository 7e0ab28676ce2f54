"""Adaptive minmax background subtraction (Cao et al. 2007, seed §3.5.3, ref. [69]), plain and weighted.

As the reference MATLAB implementation computes it (``../shared/data/README.md``, adaptive-minmax
section; on all 268 reference runs, plain and weighted, the background within 3.1e-10 of the
spectrum's range, FS within 3e-10 relative, orders, iteration counts and stop reasons equal), with
``p`` the number of points:

1. *Modified polynomial fit* of order n, plain: least-squares fit ``f`` of a working copy ``w``
   (initially the spectrum ``y``), then ``w = min(y, f)`` (the minimum with the *original* spectrum);
   the *constrained* fit resets the first and last point of ``w`` to ``y``. With ``R_k`` the number of
   points with ``y < f`` after fit k, the iteration stops after fit k when k > ``stable_iterations``
   (10) and the last ten ``R`` are equal (stop reason ``stable``), or at k = ``max_iter`` (200, ``cap``).
2. FS ratio (fluorescence to signal) from the order-``fs_fit_order`` (4) unconstrained fit:
   ``FS = (max f − min f) / (max(y − f) − min(y − f))``.
3. Order from FS: below the thresholds 0.2, 0.75, 8.5, 55, 240 → orders 1, 2, 3, 4, 5, else 6.
4. Four fits, orders {n, n+1} × {unconstrained, constrained} (the FS fit is reused when it is one of
   them); the background is their point-wise maximum.
5. The step subtracts it and clips negative values to 0 (``scale_to_unit`` also scales to 0..1 as the
   reference does; the seed chain leaves that to ``normalize_minmax``).

The **weighted** variant (seed §3.5.3: "weights certain points to reduce the likelihood of the
estimated background having a higher intensity than the spectrum") replaces the fit of step 1, and so
its FS ratio and order come from the *weighted* order-4 fit. The first fit is the plain least-squares
fit of ``y``. After fit k, ``O`` is the set of points with ``y < f`` (the end points count like the
others): if ``O`` is empty the iteration stops (``none_above``), and after fit ``max_iter + 1`` (201)
too (``cap``). If ``O`` is the same set as after the fit before, the fraction ``f`` (3 %) doubles while
below 50 % and otherwise the iteration stops (``settled``); a changed ``O`` sets it back to 3 %. The
next fit is least squares on the ``p`` points ``(x, min(y, f))`` (end points reset to ``y`` when
constrained) plus ``round(max(floor, f) · p)`` extra copies of each point of ``O`` — integer weights of
a weighted least-squares problem — with floor 1 % up to fit 49, 10 % from fit 50, 20 % from 100 and
40 % from 150.

Both variants run in a compiled kernel (:mod:`sensorbot.spectra.preprocessing._minmax`) in coefficient
space of one nested orthonormal polynomial basis of the axis mapped to [-1, 1] (so that a spectrum's
result does not depend on its batch): all fits of a spectrum in one call, chunks of spectra in threads.
After ``transform`` the step holds per spectrum the FS ratio, the order, and for each of the five fits
(FS fit, order and order+1 unconstrained, order and order+1 constrained) the iteration count and the
stop reason (``reused`` for the fit that is the FS fit); :meth:`AdaptiveMinmax.diagnostics` gives them
as a table, which the ``preprocess_only`` experiment logs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
import pandas as pd

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.preprocessing._polyfit import CHUNK, basis, resolve_jobs, run_chunked
from sensorbot.spectra.preprocessing.base import BackgroundStep, flat_rows

FS_THRESHOLDS = (0.2, 0.75, 8.5, 55.0, 240.0)
FS_ORDERS = (1, 2, 3, 4, 5, 6)
#: The five fits of a spectrum, in the order the reference runs them (diagnostics columns).
FITS = ("fs_fit", "order_unconstrained", "order+1_unconstrained", "order_constrained", "order+1_constrained")
REUSED = "reused"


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
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference's modified polynomial fits of every row of ``Y``; returns ``(fits, iterations, stops)``.

    ``fits`` ``(n, p)``: the last fit of each spectrum; ``iterations`` ``(n,)``: fits done; ``stops``
    ``(n,)``: how each stopped (``stable``/``cap`` plain, ``settled``/``none_above``/``cap`` weighted).
    See the module docs for both iterations and their stopping rules.
    """
    fits = np.full(Y.shape, -np.inf)
    ks = np.full((Y.shape[0], 1), order + 1, dtype=np.int64)
    pinned = np.full((Y.shape[0], 1), constrained)
    iterations, stops = _max_of_fits(Y, wavenumbers, ks, pinned, fits, weighted, max_iter, stable_iterations, n_jobs)
    return fits, iterations[:, 0], stops[:, 0]


def _max_of_fits(
    Y: np.ndarray,
    wavenumbers: np.ndarray,
    ks: np.ndarray,
    constrained: np.ndarray,
    out: np.ndarray,
    weighted: bool,
    max_iter: int,
    stable_iterations: int,
    n_jobs: int,
    basis_order: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``out[i] = max(out[i], fits of row i)``: fit ``s`` of row ``i`` has ``ks[i, s]`` basis functions
    (order + 1; ≤ 0: none) and pinned end points where ``constrained[i, s]``. Returns the iterations
    ``(n, n_fits)`` and the stop reasons (strings; ``""`` where no fit ran). All orders share one nested
    orthonormal basis: the first ``k`` columns of the QR factor of the Vandermonde matrix of
    ``basis_order`` (default: the highest order in ``ks``) span the polynomials of order ``k − 1``.
    A fixed ``basis_order`` makes a row's result independent of the other rows in the batch.
    """
    from sensorbot.spectra.preprocessing._minmax import STOP_NAMES, max_of_fits

    n, p = Y.shape
    iterations = np.zeros(ks.shape, dtype=np.int64)
    codes = np.zeros(ks.shape, dtype=np.int8)
    names = np.array(["", *(STOP_NAMES[c] for c in sorted(STOP_NAMES))])
    if n == 0 or not (ks > 0).any():
        return iterations, names[codes]
    B = basis(wavenumbers, int(ks.max()) - 1 if basis_order is None else basis_order)
    inv_norm = np.ascontiguousarray(1.0 / np.sqrt(np.cumsum(B.Q**2, axis=1).T))
    QT = np.zeros((max(8, B.order + 1), p))  # the fused kernels read 4 or 8 rows
    QT[: B.order + 1] = B.QT
    Y = np.ascontiguousarray(Y, dtype=np.float64)
    ks = np.ascontiguousarray(ks, dtype=np.int64)
    constrained = np.ascontiguousarray(constrained, dtype=np.bool_)

    def work(rows: slice) -> None:
        max_of_fits(
            Y, B.Q, QT, inv_norm, ks, constrained, weighted, max_iter, stable_iterations,
            out, iterations, codes, rows.start, rows.stop,
        )  # fmt: skip

    run_chunked(work, n, n_jobs, chunk=max(1, min(CHUNK, -(-n // (4 * resolve_jobs(n_jobs))))))
    return iterations, names[codes]


def fs_order(fs: np.ndarray, thresholds: tuple[float, ...], orders: tuple[int, ...]) -> np.ndarray:
    """Polynomial order per FS ratio: ``orders[i]`` for the first threshold ``FS < thresholds[i]``."""
    return np.asarray(orders)[np.searchsorted(np.asarray(thresholds), fs, side="right")]


@dataclass
class AdaptiveMinmaxResult:
    """Background ``(n, p)``, FS ratio and chosen order per spectrum, the rows that failed, and per fit
    (columns :data:`FITS`) its iteration count ``(n, 5)`` and stop reason (``""``: not run)."""

    background: np.ndarray
    fs_ratio: np.ndarray
    order: np.ndarray
    failures: dict[int, str]
    fit_iterations: np.ndarray
    fit_stop: np.ndarray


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
    background = np.full((n, p), np.nan)
    fs = np.full(n, np.nan)
    chosen = np.zeros(n, dtype=np.int64)
    iterations = np.zeros((n, len(FITS)), dtype=np.int64)
    stops = np.full((n, len(FITS)), "", dtype=f"<U{max(len(REUSED), 10)}")
    failures: dict[int, str] = {}
    ok = ~flat_rows(Y)
    for i in np.flatnonzero(~ok):
        failures[int(i)] = "constant spectrum: the fluorescence-to-signal ratio is 0/0"
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return AdaptiveMinmaxResult(background, fs, chosen, failures, iterations, stops)
    Yk = Y[idx] if idx.size < n else Y
    m = Yk.shape[0]
    top = max(max(orders) + 1, fs_fit_order)

    def fits(ks: np.ndarray, constrained: np.ndarray, out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _max_of_fits(Yk, wavenumbers, ks, constrained, out, weighted, max_iter, stable_iterations, n_jobs, top)

    f_fs = np.full(Yk.shape, -np.inf)
    fs_iter, fs_stop = fits(np.full((m, 1), fs_fit_order + 1), np.zeros((m, 1), bool), f_fs)
    resid = np.ptp(Yk - f_fs, axis=1)
    # A residual at rounding level (the spectrum is the polynomial) counts as no signal at all.
    flat = resid <= 1e-12 * np.ptp(Yk, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(flat, np.inf, np.ptp(f_fs, axis=1) / np.where(flat, 1.0, resid))
    order = fs_order(ratio, thresholds, orders)
    # All four fits of a spectrum in one pass over the batch; the FS fit is one of them when its order
    # is n or n + 1: it starts the maximum instead of being fitted again.
    reuse = (order == fs_fit_order) | (order + 1 == fs_fit_order)
    bg = np.where(reuse[:, None], f_fs, -np.inf)
    ks = np.stack([order + 1, order + 2, order + 1, order + 2], axis=1)
    reused = np.zeros(ks.shape, dtype=bool)
    reused[:, 0] = order == fs_fit_order
    reused[:, 1] = order + 1 == fs_fit_order
    ks[reused] = 0
    four_iter, four_stop = fits(ks, np.tile([False, False, True, True], (m, 1)), bg)
    four_stop[reused] = REUSED
    background[idx] = bg
    fs[idx] = ratio
    chosen[idx] = order
    iterations[idx] = np.hstack([fs_iter, four_iter])
    stops[idx] = np.hstack([fs_stop, four_stop])
    return AdaptiveMinmaxResult(background, fs, chosen, failures, iterations, stops)


class MinmaxDiagnostics:
    """Per-spectrum diagnostics of an adaptive-minmax step after ``transform``."""

    fs_ratio_: np.ndarray
    order_: np.ndarray
    fit_iterations_: np.ndarray
    fit_stop_: np.ndarray

    def _keep(self, result: AdaptiveMinmaxResult) -> None:
        self.fs_ratio_ = result.fs_ratio
        self.order_ = result.order
        self.fit_iterations_ = result.fit_iterations
        self.fit_stop_ = result.fit_stop

    def diagnostics(self) -> pd.DataFrame:
        """One row per spectrum of the last ``transform``: ``fs_ratio``, ``order``, and per fit of
        :data:`FITS` ``<fit>_iterations`` and ``<fit>_stop`` (``reused``: the FS fit; empty: the spectrum
        failed before this step or in it)."""
        table = pd.DataFrame({"fs_ratio": self.fs_ratio_, "order": self.order_})
        for j, name in enumerate(FITS):
            table[f"{name}_iterations"] = self.fit_iterations_[:, j]
            table[f"{name}_stop"] = self.fit_stop_[:, j]
        return table


@PREPROCESS.register("adaptive_minmax")
@declared
class AdaptiveMinmax(MinmaxDiagnostics, BackgroundStep):
    """Adaptive minmax background subtraction (Cao et al. 2007), plain or weighted; see module docs.

    After ``transform`` the fitted ``background_`` ``(n, p)``, ``fs_ratio_``, ``order_``,
    ``fit_iterations_`` and ``fit_stop_`` ``(n, 5)`` of every spectrum of the batch are available (NaN,
    0 or ``""`` for failed spectra); :meth:`diagnostics` tabulates them.
    """

    per_spectrum = ("background_", "fs_ratio_", "order_", "fit_iterations_", "fit_stop_")

    variant: Literal["plain", "weighted"] = "plain"
    fs_fit_order: Annotated[int, Ge(0), Doc("order of the polynomial fitted to estimate the FS ratio")] = 4
    fs_thresholds: list[float] = field(default_factory=lambda: list(FS_THRESHOLDS))
    orders: list[Annotated[int, Ge(0)]] = field(default_factory=lambda: list(FS_ORDERS))
    max_iter: Annotated[int, Ge(1)] = 200
    stable_iterations: Annotated[int, Ge(1)] = 10
    clip_negative: bool = True
    scale_to_unit: bool = False
    n_jobs: int = -1

    def check_relations(self) -> None:
        if len(self.orders) != len(self.fs_thresholds) + 1:
            raise ValueError(
                f"orders needs one entry more than fs_thresholds (one order per FS interval), got "
                f"{len(self.orders)} orders for {len(self.fs_thresholds)} thresholds"
            )
        if list(self.fs_thresholds) != sorted(self.fs_thresholds):
            raise ValueError(f"fs_thresholds must be ascending, got {self.fs_thresholds}")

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
        self._keep(result)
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
