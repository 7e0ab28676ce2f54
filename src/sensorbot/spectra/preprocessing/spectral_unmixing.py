"""Multi-reference artifact removal and spectral unmixing as one convex problem (cvxpy), seed §3.5.3.

Extends :mod:`~sensorbot.spectra.preprocessing.artifact_removal` from one measured artifact to ``k``
reference spectra ``A`` (artifacts of the optical path, or pure components of a mixture). Every
spectrum ``y`` is fitted as ``y = Aᵀ w + V c + r`` by least squares, ``min ‖r‖²``, with

* ``w ≥ 0`` — the abundances (a reference never enters with a negative amount);
* optionally ``Σ w = 1`` (``sum_to_one``: fractions of a fully explained mixture, linear unmixing);
* optionally ``r ≥ 0`` (``nonnegative_residual``: the references may not explain more signal than the
  spectrum holds, so removing them never digs negative bands);
* ``V c`` an optional polynomial of ``poly_order`` (fluorescence under everything, any sign).

With the residual constraint or the sum constraint this is a quadratic program with no closed form,
solved for the whole batch as one cvxpy problem (``(n, k)`` abundances, one Clarabel solve). Without
them it is non-negative least squares, and the test checks it against ``scipy.optimize.nnls``.

``subtract: true`` (artifact removal) returns ``y − Aᵀ w``, the spectrum without the references;
``false`` returns the residual ``r`` (what no reference and no baseline explains). Either way
``abundances_`` ``(n, k)`` holds ``w`` and ``residual_norm_`` ``‖r‖`` per spectrum.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Ge, declared
from sensorbot.spectra.preprocessing._polyfit import basis
from sensorbot.spectra.preprocessing.artifact_removal import load_artifact, reference_on_axis
from sensorbot.spectra.preprocessing.base import PreprocessStep, check_axis


@PREPROCESS.register("spectral_unmixing")
@declared
class SpectralUnmixing(PreprocessStep):
    """Fit non-negative amounts of ``k`` reference spectra (see module docs); remove them or keep the residual.

    References are two-column files (``paths``, cm⁻¹ and intensity, absolute or relative to the
    repository root) or inline: ``reference_wavenumbers`` (one axis) and ``reference_intensities``
    (one list per reference).
    """

    per_spectrum = ("abundances_", "residual_norm_")

    paths: list[str] | None = None
    reference_wavenumbers: list[float] | None = None
    reference_intensities: list[list[float]] | None = None
    poly_order: Annotated[int, Ge(0)] | None = None
    sum_to_one: bool = False
    nonnegative_residual: bool = False
    subtract: bool = True
    resample: bool = False

    def check_relations(self) -> None:
        if (not self.paths) == (self.reference_wavenumbers is None):
            raise ValueError(
                "give the references either as 'paths' (two-column files) or as 'reference_wavenumbers' + "
                "'reference_intensities' (one list per reference)"
            )
        if self.reference_wavenumbers is not None and (
            not self.reference_intensities
            or any(len(r) != len(self.reference_wavenumbers) for r in self.reference_intensities)
        ):
            raise ValueError(
                "every list in 'reference_intensities' must have as many values as 'reference_wavenumbers'"
            )

    def min_points(self) -> int:
        return (self.poly_order or 0) + 3

    def references_on(self, wavenumbers: np.ndarray) -> np.ndarray:
        """The references ``(k, p)`` on the spectra's axis."""
        if self.paths:
            from sensorbot.spectra.readers.base import resolve_path

            rows = []
            for path in self.paths:
                w, a = load_artifact(resolve_path(path))
                check_axis(w, a.size, f"reference {path}")
                rows.append(reference_on_axis(w, a, wavenumbers, self.resample, f"the reference {path}"))
            A = np.stack(rows)
        else:
            w = np.asarray(self.reference_wavenumbers, dtype=np.float64)
            order = np.argsort(w)
            A = np.asarray(self.reference_intensities, dtype=np.float64)[:, order]
            check_axis(w[order], A.shape[1], "reference spectra")
            A = reference_on_axis(w[order], A, wavenumbers, self.resample, "the reference spectra")
        if not np.all(np.isfinite(A)):
            raise ValueError("the reference spectra contain NaN or inf")
        return A

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        A = self.references_on(wavenumbers)
        W, R = self._solve(X, A, wavenumbers, failures)
        self.abundances_ = W
        self.residual_norm_ = np.linalg.norm(R, axis=1)
        return (X - W @ A if self.subtract else R), wavenumbers

    def _solve(
        self, X: np.ndarray, A: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        import cvxpy as cp

        n, k = X.shape[0], A.shape[0]
        if n == 0:
            return np.zeros((0, k)), np.zeros((0, X.shape[1]))
        # one scale for spectra and references keeps the abundances as they are and the solver well conditioned
        scale = float(max(np.abs(X).max(), np.abs(A).max(), 1e-300))
        Xs, As = X / scale, A / scale
        W = cp.Variable((n, k), nonneg=True)
        model = W @ As
        if self.poly_order is not None:
            C = cp.Variable((n, self.poly_order + 1))
            model = model + C @ basis(wavenumbers, self.poly_order).QT
        residual = Xs - model
        constraints = []
        if self.sum_to_one:
            constraints.append(cp.sum(W, axis=1) == 1)
        if self.nonnegative_residual:
            constraints.append(residual >= 0)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(residual)), constraints)
        problem.solve(solver=cp.CLARABEL)
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            w = np.maximum(np.asarray(W.value), 0.0)
            return w, np.asarray(residual.value) * scale
        if n == 1:
            failures[0] = (
                f"unmixing problem is {problem.status} (sum_to_one={self.sum_to_one}, "
                f"nonnegative_residual={self.nonnegative_residual})"
            )
            return np.full((1, k), np.nan), np.full(X.shape, np.nan)
        # an infeasible spectrum makes the joint problem infeasible: find it by solving the rows apart
        parts = []
        for i in range(n):
            local: dict[int, str] = {}
            parts.append(self._solve(X[i : i + 1], A, wavenumbers, local))
            if local:
                failures[i] = local[0]
        return np.vstack([p[0] for p in parts]), np.vstack([p[1] for p in parts])
