"""Spike (cosmic ray) and impulse-noise removal (seed §3.5.3: "a median filter to remove spikes").

- ``median_filter``: running median of odd ``window`` points, the seed's first step (window 5). With
  ``edges: zeros`` it equals ``scipy.signal.medfilt`` (and MATLAB ``medfilt1``), which pad with zeros;
  ``nearest``/``reflect`` avoid the dip that zero padding puts at both ends.
- ``spike_removal``: Whitaker & Hayes (2018) — modified z-score of the first difference,
  ``z = 0.6745 (Δy − median Δy) / MAD(Δy)``; points next to a difference with ``|z| > threshold`` are
  spikes and are replaced by the mean of the non-spike points within ``±window``. When more than half
  of the differences are equal (quantised or flat data) the MAD is 0 and the plain formula divides by
  zero (peers then flag everything or nothing); the guard falls back to the mean absolute deviation
  (``z = (Δy − median) / (1.2533 · meanAD)``, Iglewicz & Hoaglin 1993) and, if that is 0 too, finds
  no spike.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from scipy import ndimage

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep

_EDGE_MODES = {"zeros": "constant", "nearest": "nearest", "reflect": "reflect"}


@PREPROCESS.register("median_filter")
@declared
class MedianFilter(PreprocessStep):
    """Running median over ``window`` points (odd, ≥ 1) along the axis of every spectrum."""

    window: Annotated[int, Ge(1), Unit("points"), Doc("odd")] = 5
    edges: Literal["zeros", "nearest", "reflect"] = "zeros"

    def check_relations(self) -> None:
        if self.window % 2 == 0:
            raise ValueError(f"window must be an odd number of points >= 1, got {self.window}")

    def min_points(self) -> int:
        return self.window

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.window == 1 or X.shape[0] == 0:
            return X.copy(), wavenumbers
        out = ndimage.median_filter(X, size=(1, self.window), mode=_EDGE_MODES[self.edges], cval=0.0)
        return out, wavenumbers


def modified_z_scores(X: np.ndarray) -> np.ndarray:
    """Row-wise modified z-scores of the first difference, ``(n, p-1)``, with the zero-MAD guard."""
    d = np.diff(X, axis=1)
    med = np.median(d, axis=1, keepdims=True)
    dev = np.abs(d - med)
    mad = np.median(dev, axis=1, keepdims=True)
    mean_ad = dev.mean(axis=1, keepdims=True)
    # 0.6745 = Φ⁻¹(0.75) makes MAD consistent with σ; 1.2533 = √(π/2) does the same for meanAD.
    scale = np.where(mad > 0, mad / 0.6745, mean_ad * 1.2533)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(scale > 0, (d - med) / scale, 0.0)
    return z


@PREPROCESS.register("spike_removal")
@declared
class SpikeRemoval(PreprocessStep):
    """Cosmic-ray removal by modified z-score on the first difference (Whitaker & Hayes 2018).

    After ``transform``, ``spike_mask_`` ``(n, p)`` marks the points that were replaced or flagged.
    """

    per_spectrum = ("spike_mask_",)

    threshold: Annotated[float, Gt(0), Doc("modified z-score above which a point is a spike")] = 6.0
    window: Annotated[int, Ge(1), Unit("points")] = 3

    def min_points(self) -> int:
        return 2 * self.window + 2

    def spike_mask(self, X: np.ndarray) -> np.ndarray:
        """Boolean ``(n, p)``: points adjacent to a difference whose ``|z|`` exceeds the threshold."""
        flagged = np.abs(modified_z_scores(X)) > self.threshold
        mask = np.zeros(X.shape, dtype=bool)
        mask[:, 1:] |= flagged
        mask[:, :-1] |= flagged
        return mask

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        if X.shape[0] == 0:
            return X.copy(), wavenumbers
        spikes = self.spike_mask(X)
        keep = (~spikes).astype(np.float64)
        size = (1, 2 * self.window + 1)
        # Windowed sums of the non-spike values and their count (uniform_filter = mean over the window).
        sums = ndimage.uniform_filter(X * keep, size=size, mode="constant")
        counts = ndimage.uniform_filter(keep, size=size, mode="constant")
        with np.errstate(divide="ignore", invalid="ignore"):
            local_mean = sums / counts
        replace = spikes & (counts > 1e-12)
        out = np.where(replace, local_mean, X)
        self.spike_mask_ = spikes
        return out, wavenumbers
