"""Principal component scores (seed §3.5.4): the fewest components explaining ≥ 95 % of the variance.

The seed keeps "only the most significant components that account for at least 95 % of the variance
in the spectra being analysed"; ``n_components`` fixes the number instead.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.decomposition import PCA
from sklearn.utils.validation import check_array, check_is_fitted

from sensorbot.registry import FEATURE
from sensorbot.registry.declare import Doc, Ge, Gt, Le, declared

Variance = Annotated[float, Gt(0), Le(1), Doc("fraction of the variance the kept components explain")]
NComponents = Annotated[int | None, Ge(1), Doc("fixed number of components; overrides variance")]


def n_components_for_variance(explained_variance_ratio: np.ndarray, variance: float) -> int:
    """The fewest leading components whose explained-variance ratios sum to at least ``variance``.

    ``explained_variance_ratio`` is sorted descending (one row per fold when 2-D; returns per row).
    A tolerance of a few ulps keeps a threshold of exactly 1.0 reachable despite rounding.
    """
    cumulative = np.cumsum(explained_variance_ratio, axis=-1)
    reached = cumulative >= variance - 1e-12
    return np.argmax(reached, axis=-1) + 1


def orient_by_scores(scores: np.ndarray) -> np.ndarray:
    """Signs (±1 per component) making each component's largest-magnitude training score positive.

    PCA fixes components only up to sign; one deterministic rule shared by :class:`PCAFeatures` and
    the per-fold Gram-matrix PCA makes both give the same scores (``scores`` is ``(..., n, k)``).
    """
    rows = np.argmax(np.abs(scores), axis=-2)
    picked = np.take_along_axis(scores, rows[..., None, :], axis=-2)[..., 0, :]
    return np.where(picked < 0, -1.0, 1.0)


def check_component_request(n_components: int | None, n_samples: int, n_features: int) -> None:
    """A clear error when more components are requested than the data can have."""
    limit = min(n_samples, n_features)
    if n_components is not None and n_components > limit:
        raise ValueError(
            f"pca: n_components={n_components} requested, but {n_samples} spectra × {n_features} points "
            f"allow at most {limit} components; lower feature.n_components or use feature.variance"
        )


@FEATURE.register("pca")
@declared
class PCAFeatures(TransformerMixin, BaseEstimator):
    """PCA scores of mean-centred spectra.

    ``variance`` (fraction, 0 < v ≤ 1, default 0.95 as the seed) selects the fewest components that
    explain at least that fraction of the total variance; ``n_components`` (if given) fixes the number
    and overrides ``variance``. Fitted attributes mirror scikit-learn's PCA (``mean_``,
    ``components_``, ``explained_variance_``, ``explained_variance_ratio_``, ``n_components_``); the
    decomposition itself is scikit-learn's full SVD, so the subspace equals ``sklearn.decomposition.PCA``;
    each component is oriented so that its largest-magnitude training score is positive.
    """

    variance: Variance = 0.95
    n_components: NComponents = None

    def fit(self, X: np.ndarray, y: np.ndarray | None = None) -> PCAFeatures:
        X = check_array(X, dtype=np.float64)
        n, p = X.shape
        check_component_request(self.n_components, n, p)
        full = PCA(svd_solver="full").fit(X)
        if self.n_components is not None:
            k = self.n_components
        else:
            k = int(n_components_for_variance(full.explained_variance_ratio_, self.variance))
        components = full.components_[:k]
        components = components * orient_by_scores((X - full.mean_) @ components.T)[:, None]
        # Contiguous copies: a reloaded (skops) model then runs the very same BLAS path, bit for bit.
        self.mean_ = np.ascontiguousarray(full.mean_)
        self.components_ = np.ascontiguousarray(components)
        self.explained_variance_ = np.ascontiguousarray(full.explained_variance_[:k])
        self.explained_variance_ratio_ = np.ascontiguousarray(full.explained_variance_ratio_[:k])
        self.n_components_ = k
        self.n_features_in_ = p
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "components_")
        X = check_array(X, dtype=np.float64)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"pca: fitted on {self.n_features_in_} points per spectrum, got {X.shape[1]}")
        return (X - self.mean_) @ self.components_.T

    def get_feature_names_out(self, input_features: object = None) -> np.ndarray:
        check_is_fitted(self, "components_")
        return np.array([f"pc{i + 1}" for i in range(self.n_components_)], dtype=object)
