"""Savitzky–Golay smoothing and derivatives (Savitzky & Golay, Anal. Chem. 36, 1627, 1964).

``savgol`` fits a polynomial of ``polyorder`` to every window of ``window`` points and replaces the
centre point by the fit's value (``deriv: 0``, smoothing) or its ``deriv``-th derivative, via
:func:`scipy.signal.savgol_filter` along the whole batch at once. Derivatives are per cm⁻¹: the point
spacing is the mean spacing of the axis (a.u. per (cm⁻¹)^deriv), which assumes a near-uniform axis
(bin first otherwise). ``mode`` is scipy's edge handling.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from scipy.signal import savgol_filter

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep


@PREPROCESS.register("savgol")
@declared
class SavitzkyGolay(PreprocessStep):
    """Savitzky–Golay smoothing (``deriv: 0``) or derivative of order ``deriv`` (module docs)."""

    window: Annotated[int, Ge(3), Unit("points"), Doc("odd window length")] = 11
    polyorder: Annotated[int, Ge(0), Doc("polynomial order, < window")] = 2
    deriv: Annotated[int, Ge(0), Doc("derivative order, <= polyorder; 0 smooths")] = 0
    mode: Literal["interp", "mirror", "nearest", "constant", "wrap"] = "interp"

    def check_relations(self) -> None:
        if self.window % 2 == 0:
            raise ValueError(f"window must be an odd number of points >= 3, got {self.window}")
        if self.polyorder >= self.window:
            raise ValueError(f"polyorder must be >= 0 and < window ({self.window}), got {self.polyorder}")
        if self.deriv > self.polyorder:
            raise ValueError(f"deriv must be between 0 and polyorder ({self.polyorder}), got {self.deriv}")

    def min_points(self) -> int:
        return self.window

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        if X.shape[0] == 0:
            return X.copy(), wavenumbers
        delta = float(np.mean(np.diff(wavenumbers)))
        out = savgol_filter(X, self.window, self.polyorder, deriv=self.deriv, delta=delta, axis=1, mode=self.mode)
        return out, wavenumbers
