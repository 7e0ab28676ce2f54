"""Batched iterated polynomial fits: the numerical engine of modpoly, imodpoly and adaptive minmax.

All fits of one order share one basis: the Vandermonde matrix of the axis mapped to [-1, 1]
(centred and scaled: far better conditioned than raw wavenumbers) orthonormalised by QR, ``V = Q R``.
An unweighted least-squares fit of a whole batch ``W`` ``(m, p)`` is then two matrix products,
``F = (W Q) Qᵀ``; a fit with per-spectrum weights ``ω`` solves the small ``(k, k)`` normal equations
``(Qᵀ Ω Q) c = Qᵀ Ω w`` of every spectrum in one batched solve. Spectra are processed in chunks
(cache-sized) and leave the iteration as soon as their own stopping rule is met, so a batch costs
what its spectra need, not ``max_iter`` each; chunks run in parallel threads (numpy and BLAS release
the GIL) with BLAS pinned to one thread per worker.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

CHUNK = 64  # spectra per chunk: a (64, ~1300) float64 block stays in L2 cache


@dataclass(frozen=True)
class PolyBasis:
    """Orthonormal polynomial basis ``Q`` ``(p, order+1)`` of an axis mapped to [-1, 1]."""

    order: int
    Q: np.ndarray
    QT: np.ndarray
    outer: np.ndarray  # (p, k*k): row i is vec(q_i q_iᵀ), for batched Qᵀ Ω Q

    def fit(self, W: np.ndarray) -> np.ndarray:
        """Unweighted least-squares fits of every row of ``W``."""
        return (W @ self.Q) @ self.QT

    def fit_weighted(self, W: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Weighted least-squares fits, one weight vector per row (weights ≥ 0, enough nonzero)."""
        k = self.order + 1
        gram = (weights @ self.outer).reshape(-1, k, k)
        rhs = (weights * W) @ self.Q
        coef = np.linalg.solve(gram, rhs[:, :, None])[:, :, 0]
        return coef @ self.QT


def unit_axis(wavenumbers: np.ndarray) -> np.ndarray:
    """The axis mapped affinely onto [-1, 1] (pybaselines' ``x_domain`` convention)."""
    lo, hi = float(wavenumbers[0]), float(wavenumbers[-1])
    return (2.0 * wavenumbers - (hi + lo)) / (hi - lo)


@lru_cache(maxsize=64)
def _basis_cached(axis_bytes: bytes, order: int) -> PolyBasis:
    t = np.frombuffer(axis_bytes, dtype=np.float64)
    V = np.vander(t, order + 1, increasing=True)
    Q, _ = np.linalg.qr(V)
    Q = np.ascontiguousarray(Q)
    outer = np.einsum("pi,pj->pij", Q, Q).reshape(t.size, -1)
    return PolyBasis(order, Q, np.ascontiguousarray(Q.T), np.ascontiguousarray(outer))


def basis(wavenumbers: np.ndarray, order: int) -> PolyBasis:
    """The (cached) orthonormal basis of ``order`` on this axis."""
    if wavenumbers.size <= order:
        raise ValueError(
            f"a polynomial of order {order} needs more than {order} points; the spectra have {wavenumbers.size}"
        )
    return _basis_cached(np.ascontiguousarray(unit_axis(wavenumbers)).tobytes(), order)


def resolve_jobs(n_jobs: int) -> int:
    """``n_jobs`` ≤ 0 means all cores (sklearn's ``-1``)."""
    cores = os.cpu_count() or 1
    return cores if n_jobs <= 0 else min(n_jobs, cores)


def run_chunked(func: Callable[[slice], None], n_rows: int, n_jobs: int, chunk: int = CHUNK) -> None:
    """Call ``func(rows)`` for consecutive row slices, in ``n_jobs`` threads when that can pay."""
    slices = [slice(s, min(s + chunk, n_rows)) for s in range(0, n_rows, chunk)]
    jobs = min(resolve_jobs(n_jobs), len(slices))
    if jobs <= 1:
        for rows in slices:
            func(rows)
        return
    from threadpoolctl import threadpool_limits

    # One BLAS thread per worker: the products are small, oversubscription only costs.
    with threadpool_limits(limits=1, user_api="blas"), ThreadPoolExecutor(max_workers=jobs) as pool:
        for future in [pool.submit(func, rows) for rows in slices]:
            future.result()


def retire_rows(
    done: np.ndarray,
    active: np.ndarray,
    start: int,
    result: np.ndarray,
    out: np.ndarray,
    iterations: np.ndarray,
    it: int,
    state: tuple[np.ndarray | None, ...],
) -> tuple[np.ndarray, tuple[np.ndarray | None, ...]] | None:
    """Write the finished rows of an iterating chunk and drop them from its per-row state.

    ``active``: chunk-relative indices of the rows still iterating (chunk starts at row ``start``);
    rows where ``done`` get ``out[row] = result`` and ``iterations[row] = it + 1``. Returns the
    remaining ``active`` and ``state`` (``None`` entries pass through), or ``None`` when no row is left.
    """
    dst = start + active[done]
    out[dst] = result[done]
    iterations[dst] = it + 1
    keep = ~done
    if not keep.any():
        return None
    return active[keep], tuple(None if s is None else s[keep] for s in state)
