"""Intensity normalisation (seed §3.5.3: "normalized to the range of 0-1 ... by subtracting the minimum
value and dividing by the maximum value").

- ``normalize_minmax``: ``(y − min y) / (max y − min y)`` (the seed; min and max of the shifted
  spectrum, so the result spans exactly 0..1);
- ``normalize_vector``: divide by the Euclidean (L2) norm;
- ``normalize_area``: divide by the area under the spectrum (trapezoid rule on the wavenumber axis,
  cm⁻¹; absolute values, so the area is positive);
- ``snv``: standard normal variate, ``(y − mean y) / std y`` (Barnes et al. 1989);
- ``normalize_band``: divide by the maximum (or the area) inside a reference band ``[start, stop]``
  cm⁻¹ (e.g. the 1445 cm⁻¹ CH₂ band of tissue, the 1001 cm⁻¹ phenylalanine band).

A spectrum whose divisor is zero (constant spectrum, zero norm, no signal in the band) fails and is
reported by index rather than becoming inf/NaN garbage.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.preprocessing.base import PreprocessStep, WavenumberRange, flat_rows


def _divide(X: np.ndarray, divisor: np.ndarray, failures: dict[int, str], what: str) -> np.ndarray:
    """``X / divisor`` per row; rows with a zero or non-finite divisor fail with reason ``what``."""
    divisor = divisor.reshape(-1, 1)
    bad = ~(np.abs(divisor[:, 0]) > 0) | ~np.isfinite(divisor[:, 0])
    for i in np.flatnonzero(bad):
        failures[int(i)] = what
    safe = np.where(bad[:, None], 1.0, divisor)
    return X / safe


@PREPROCESS.register("normalize_minmax")
class NormalizeMinmax(PreprocessStep):
    """Scale each spectrum to 0..1: subtract its minimum, divide by its (new) maximum."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        shifted = X - X.min(axis=1, keepdims=True)
        divisor = np.where(flat_rows(X), 0.0, shifted.max(axis=1))
        return _divide(shifted, divisor, failures, "constant spectrum: max - min is 0"), wavenumbers


@PREPROCESS.register("normalize_vector")
class NormalizeVector(PreprocessStep):
    """Divide each spectrum by its L2 norm."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        return _divide(X, np.linalg.norm(X, axis=1), failures, "zero spectrum: its L2 norm is 0"), wavenumbers


@PREPROCESS.register("normalize_area")
class NormalizeArea(PreprocessStep):
    """Divide each spectrum by the area under ``|y|`` over the axis (trapezoid rule, a.u.·cm⁻¹)."""

    def min_points(self) -> int:
        return 2

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        area = np.trapezoid(np.abs(X), wavenumbers, axis=1)
        return _divide(X, area, failures, "zero spectrum: its area is 0"), wavenumbers


@PREPROCESS.register("snv")
@declared
class StandardNormalVariate(PreprocessStep):
    """Standard normal variate: centre each spectrum on its mean and divide by its standard deviation."""

    ddof: Literal[0, 1] = 1

    def min_points(self) -> int:
        return 2

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        centred = X - X.mean(axis=1, keepdims=True)
        std = np.where(flat_rows(X), 0.0, X.std(axis=1, ddof=self.ddof))
        return _divide(centred, std, failures, "constant spectrum: its standard deviation is 0"), wavenumbers


@PREPROCESS.register("normalize_band")
@declared
class NormalizeBand(WavenumberRange, PreprocessStep):
    """Divide each spectrum by its maximum (``statistic: max``) or area (``area``) in ``[start, stop]`` cm⁻¹."""

    statistic: Literal["max", "area"] = "max"

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        sel = (wavenumbers >= self.start) & (wavenumbers <= self.stop)
        need = 2 if self.statistic == "area" else 1
        if np.count_nonzero(sel) < need:
            raise ValueError(
                f"normalize_band: the reference band [{self.start:g}, {self.stop:g}] cm^-1 holds "
                f"{np.count_nonzero(sel)} points of the axis ({wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1)"
            )
        band = X[:, sel]
        if self.statistic == "max":
            divisor = band.max(axis=1)
        else:
            divisor = np.trapezoid(band, wavenumbers[sel], axis=1)
        what = f"no signal in the reference band [{self.start:g}, {self.stop:g}] cm^-1 ({self.statistic} is 0)"
        return _divide(X, divisor, failures, what), wavenumbers
