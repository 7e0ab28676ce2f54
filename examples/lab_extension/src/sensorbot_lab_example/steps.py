"""The lab's own preprocessing step, registered with sensorbot through ``sensorbot.components``."""

from __future__ import annotations

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.spectra.preprocessing.base import PreprocessStep


@PREPROCESS.register("lab_subtract_percentile")
class SubtractPercentile(PreprocessStep):
    """Subtract each spectrum's ``percentile``-th intensity: a crude flat-offset removal (a.u.)."""

    def __init__(self, percentile: float = 5.0) -> None:
        self.percentile = percentile

    def _transform(self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]):
        if not 0.0 <= self.percentile <= 100.0:
            raise ValueError(f"percentile must be within 0..100, got {self.percentile}")
        return X - np.percentile(X, self.percentile, axis=1, keepdims=True), wavenumbers
