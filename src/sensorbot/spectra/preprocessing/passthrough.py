"""``passthrough``: a step that returns the spectra unchanged.

A search space can offer it beside real steps at one position of the pipeline
(``preprocess.steps.0.name: [passthrough, asls, snip]``), so "no baseline" or "no derivative" is one of
the searched choices (the nested evaluator, scikit-learn's ``"passthrough"`` in a ``Pipeline``).
"""

from __future__ import annotations

import numpy as np

from sensorbot.registry import PREPROCESS
from sensorbot.spectra.preprocessing.base import PreprocessStep


@PREPROCESS.register("passthrough")
class Passthrough(PreprocessStep):
    """No change: the spectra and their axis as given (a "none" choice in a search space)."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        return X.copy(), wavenumbers
