"""``region_background``: redo the adaptive minmax background subtraction inside one range (seed §3.5.3).

The seed: "select a range where the background subtraction will be performed again". Adaptive minmax
(:mod:`sensorbot.spectra.preprocessing.adaptive_minmax`) runs on the points inside ``[start, stop]``
cm⁻¹ alone and that range is replaced by the spectrum minus the new background.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.preprocessing.adaptive_minmax import MinmaxDiagnostics, adaptive_minmax
from sensorbot.spectra.preprocessing.base import BackgroundStep, WavenumberRange


@PREPROCESS.register("region_background")
@declared
class RegionBackground(WavenumberRange, MinmaxDiagnostics, BackgroundStep):
    """Redo the adaptive minmax background subtraction inside ``[start, stop]`` cm⁻¹ only.

    The points outside the range are unchanged; inside, the spectrum minus the background fitted to
    that range alone (negative values clipped to 0 unless ``clip_negative`` is false). The range's
    FS ratio, order and fit diagnostics are kept as by ``adaptive_minmax``.
    """

    per_spectrum = ("background_", "fs_ratio_", "order_", "fit_iterations_", "fit_stop_")

    variant: Literal["plain", "weighted"] = "plain"
    clip_negative: bool = True
    n_jobs: int = -1

    def _region(self, wavenumbers: np.ndarray) -> np.ndarray:
        sel = (wavenumbers >= self.start) & (wavenumbers <= self.stop)
        if np.count_nonzero(sel) < 10:
            raise ValueError(
                f"region_background: {np.count_nonzero(sel)} points of the axis "
                f"({wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1) lie in [{self.start:g}, {self.stop:g}] "
                "cm^-1; the range needs at least 10"
            )
        return sel

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        sel = self._region(wavenumbers)
        result = adaptive_minmax(
            np.ascontiguousarray(X[:, sel]),
            wavenumbers[sel],
            weighted=self.variant == "weighted",
            n_jobs=self.n_jobs,
        )
        failures.update({i: f"in [{self.start:g}, {self.stop:g}] cm^-1: {r}" for i, r in result.failures.items()})
        out = X.copy()
        out[:, sel] = self._subtract(X[:, sel], result.background)
        self.background_ = np.full(X.shape, np.nan)
        self.background_[:, sel] = result.background
        self._keep(result)
        return out, wavenumbers
