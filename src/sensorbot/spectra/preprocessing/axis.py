"""Axis steps: ``crop`` to a wavenumber range, ``exclude`` bands from it, and ``bin`` onto a common axis, so a
pipeline is complete in YAML.

``exclude`` drops the points inside given bands, the chemometric "variable exclusion" of a known
interferent: the polyene (carotenoid) bands of a biofilm on environmental microplastics (ν1 C=C near
1500–1530 cm⁻¹, ν2 C–C near 1120–1160 cm⁻¹ and their overtone and combination bands), a window or
substrate band, a region of atmospheric lines.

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


def kept_points(X: np.ndarray, wavenumbers: np.ndarray, keep: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """The columns of ``X`` and points of the axis where ``keep`` is true; fewer than 2 is an error that
    starts with ``what``."""
    if np.count_nonzero(keep) < 2:
        raise ValueError(
            f"{what} {np.count_nonzero(keep)} points of the axis {wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1"
        )
    return np.ascontiguousarray(X[:, keep]), wavenumbers[keep].copy()


@PREPROCESS.register("crop")
@declared
class Crop(WavenumberRange, PreprocessStep):
    """Keep the points with ``start ≤ wavenumber ≤ stop`` (cm⁻¹)."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        keep = (wavenumbers >= self.start) & (wavenumbers <= self.stop)
        return kept_points(X, wavenumbers, keep, f"crop: [{self.start:g}, {self.stop:g}] cm^-1 keeps")


@PREPROCESS.register("exclude")
@declared
class Exclude(PreprocessStep):
    """Drop the points inside every ``[start, stop]`` band of ``bands`` (cm⁻¹); the rest of the axis is kept."""

    bands: Annotated[list[tuple[float, float]], Unit("cm⁻¹"), Doc("[start, stop] pairs, start < stop")]

    def check_relations(self) -> None:
        if not self.bands:
            raise ValueError("bands: give at least one [start, stop] band to exclude")
        for start, stop in self.bands:
            if not stop > start:
                raise ValueError(f"bands: [{start:g}, {stop:g}]: stop must be greater than start (cm^-1)")

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        drop = np.zeros(wavenumbers.size, dtype=bool)
        for start, stop in self.bands:
            drop |= (wavenumbers >= start) & (wavenumbers <= stop)
        return kept_points(X, wavenumbers, ~drop, f"exclude: the bands {self.bands} leave")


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
