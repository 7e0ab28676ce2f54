"""Axis steps: ``crop`` to a wavenumber range and ``bin`` onto a common axis, so a pipeline is complete in YAML.

``bin`` calls :func:`sensorbot.spectra.binning.resample` (bin averaging or linear interpolation onto
``start, start+step, ..., stop`` cm⁻¹; never extrapolates: an axis that does not cover the range is
refused, or with ``coverage: crop`` the range shrinks to what the spectra cover).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Gt, Unit, declared
from sensorbot.spectra.binning import resample
from sensorbot.spectra.preprocessing.base import PreprocessStep, WavenumberRange


@PREPROCESS.register("crop")
@declared
class Crop(WavenumberRange, PreprocessStep):
    """Keep the points with ``start ≤ wavenumber ≤ stop`` (cm⁻¹)."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        keep = (wavenumbers >= self.start) & (wavenumbers <= self.stop)
        if np.count_nonzero(keep) < 2:
            raise ValueError(
                f"crop: [{self.start:g}, {self.stop:g}] cm^-1 keeps {np.count_nonzero(keep)} points of the axis "
                f"{wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1"
            )
        return np.ascontiguousarray(X[:, keep]), wavenumbers[keep].copy()


@PREPROCESS.register("bin")
@declared
class Bin(WavenumberRange, PreprocessStep):
    """Resample onto ``start..stop`` cm⁻¹ with spacing ``step`` cm⁻¹ (``mode``: bin averaging or interpolation)."""

    step: Annotated[float, Gt(0), Unit("cm⁻¹"), Doc("point spacing of the new axis")]
    mode: Literal["bin", "interpolate"] = "bin"
    coverage: Literal["refuse", "crop"] = "refuse"

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        if X.shape[0] == 0:
            axis, _, _ = resample(wavenumbers, np.zeros((1, wavenumbers.size)), **self._args())
            return np.empty((0, axis.size)), axis
        axis, out, report = resample(wavenumbers, X, **self._args())
        self.report_ = report
        return out, axis

    def _args(self) -> dict[str, object]:
        return {
            "start": self.start,
            "stop": self.stop,
            "step": self.step,
            "mode": self.mode,
            "coverage": self.coverage,
        }
