"""The spectral intensities themselves as features (seed §3.5.4: classify on intensities, no reduction)."""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_array, check_is_fitted

from sensorbot.registry import FEATURE
from sensorbot.registry.declare import declared


@FEATURE.register("intensities")
@declared
class IntensityFeatures(TransformerMixin, BaseEstimator):
    """Identity feature map: one feature per spectral point (checks the point count at transform)."""

    def fit(self, X: np.ndarray, y: np.ndarray | None = None) -> IntensityFeatures:
        self.n_features_in_ = check_array(X, dtype=np.float64).shape[1]
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "n_features_in_")
        X = check_array(X, dtype=np.float64)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"intensities: fitted on {self.n_features_in_} points, got {X.shape[1]}")
        return X
