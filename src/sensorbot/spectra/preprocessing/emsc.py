"""Extended multiplicative signal correction, EMSC (Martens & Stark, J. Pharm. Biomed. Anal. 9, 625, 1991;
for Raman: Afseth & Kohler, Chemom. Intell. Lab. Syst. 117, 92, 2012).

Every spectrum is modelled as ``x = b·r + Σ_k c_k P_k(ν̃) + e``: a multiple ``b`` of a reference
spectrum ``r`` (the mean, or median, of the training spectra, learnt by ``fit``) plus a polynomial
baseline of ``poly_order`` in the wavenumber (Legendre polynomials on the axis mapped to [−1, 1]). The
corrected spectrum is ``(x − Σ c_k P_k) / b``: baseline removed and scaled to the reference. All spectra
are fitted in one least-squares solve with many right-hand sides. A spectrum with ``b ≤ 0`` (nothing
like the reference) fails. Hand-written: no maintained Python library offers EMSC as a batch operation.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numpy.polynomial import legendre

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep


@PREPROCESS.register("emsc")
@declared
class EMSC(PreprocessStep):
    """EMSC against the training mean/median spectrum with a Legendre baseline of ``poly_order`` (module docs)."""

    per_spectrum = ("multiplier_",)

    poly_order: Annotated[int, Ge(0), Doc("order of the polynomial baseline terms")] = 2
    reference: Literal["mean", "median"] = "mean"

    def min_points(self) -> int:
        return self.poly_order + 2

    def _fit(self, X: np.ndarray, wavenumbers: np.ndarray) -> None:
        if X.shape[0] == 0:
            raise ValueError("emsc: no finite training spectrum to build the reference from")
        self.reference_ = np.median(X, axis=0) if self.reference == "median" else X.mean(axis=0)

    def _check_fitted_axis(self, axis: np.ndarray) -> None:
        fitted = getattr(self, "wavenumbers_in_", None)
        if fitted is None:
            raise ValueError("emsc: call fit (learns the reference spectrum) before transform")
        if fitted.shape != axis.shape or not np.allclose(fitted, axis):
            raise ValueError("emsc: transform needs the wavenumber axis the step was fitted on")

    def design(self, wavenumbers: np.ndarray) -> np.ndarray:
        """``(n_points, 1 + poly_order + 1)``: the reference, then the Legendre polynomials."""
        t = np.interp(wavenumbers, (wavenumbers[0], wavenumbers[-1]), (-1.0, 1.0))
        return np.column_stack([self.reference_, legendre.legvander(t, self.poly_order)])

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        M = self.design(wavenumbers)
        coef, *_ = np.linalg.lstsq(M, X.T, rcond=None)
        b = coef[0]
        for i in np.flatnonzero(~(b > 0)):
            failures[int(i)] = f"EMSC reference multiplier is {b[i]:.3g} (<= 0): the spectrum is unlike the reference"
        baseline = (M[:, 1:] @ coef[1:]).T
        self.multiplier_ = b
        return (X - baseline) / np.where(b > 0, b, 1.0)[:, None], wavenumbers
