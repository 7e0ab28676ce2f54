"""modpoly and imodpoly background estimation (Lieber & Mahadevan-Jansen 2003; Gan et al. 2006; Zhao et al. 2007).

Both follow pybaselines' definitions and stopping rules (relative change of the baseline, resp. of the
residual standard deviation, below ``tol``), batched: every iteration is one least-squares fit of the
whole chunk of spectra in the shared orthonormal basis (:mod:`sensorbot.spectra.preprocessing._polyfit`),
and spectra leave the iteration as soon as their own rule is met.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, Gt, declared
from sensorbot.spectra.preprocessing._polyfit import basis, retire_rows, run_chunked
from sensorbot.spectra.preprocessing.base import BackgroundStep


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
@declared
class ModPoly(BackgroundStep):
    """Modified polynomial background (Lieber & Mahadevan-Jansen 2003), pybaselines' definition, batched."""

    per_spectrum = ("background_",)
    # imodpoly clips at baseline + num_std·σ (its constructor sets num_std); modpoly at the baseline.
    improved = False
    num_std = 0.0

    order: Annotated[int, Ge(0), Doc("polynomial order")] = 2
    tol: Annotated[float, Gt(0), Doc("relative change that ends the iteration")] = 1e-3
    max_iter: Annotated[int, Ge(1)] = 250
    use_original: bool = False
    mask_initial_peaks: bool = False
    clip_negative: bool = True
    n_jobs: int = -1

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
            improved=self.improved,
            num_std=self.num_std,
            n_jobs=self.n_jobs,
        )
        return fits

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        self.background_ = self._fits(X, wavenumbers)
        return self._subtract(X, self.background_), wavenumbers


@PREPROCESS.register("imodpoly")
@declared
class IModPoly(ModPoly):
    """Improved modpoly (Zhao et al. 2007): clip at baseline + ``num_std``·σ; pybaselines' definition."""

    improved = True

    mask_initial_peaks: bool = True
    num_std: Annotated[float, Ge(0), Doc("standard deviations of the residual a point may rise above the fit")] = 1.0
