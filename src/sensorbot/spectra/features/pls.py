"""PLS scores as features: supervised projection onto the directions that covary most with the classes."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.cross_decomposition import PLSRegression
from sklearn.utils.multiclass import unique_labels
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

from sensorbot.registry import FEATURE
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.classifiers.plsda import one_hot


@FEATURE.register("pls")
@declared
class PLSFeatures(TransformerMixin, BaseEstimator):
    """X scores of a PLS regression of one-hot labels on the spectra (``n_components`` latent variables).

    Needs the labels at fit time (``fit(X, y)``), so inside an evaluation it is refit on every fold.
    """

    n_components: Annotated[int, Ge(1), Doc("PLS latent variables")] = 5
    scale: Annotated[bool, Doc("standardise every point before the regression")] = False

    def fit(self, X: np.ndarray, y: np.ndarray | None = None) -> PLSFeatures:
        if y is None:
            raise ValueError("pls: PLS scores are supervised; fit needs the labels")
        X, y = check_X_y(X, y, dtype=np.float64)
        limit = min(X.shape[0] - 1, X.shape[1])
        if self.n_components > limit:
            raise ValueError(
                f"pls: n_components={self.n_components} but {X.shape[0]} spectra × {X.shape[1]} points "
                f"allow at most {limit}"
            )
        self.pls_ = PLSRegression(n_components=self.n_components, scale=self.scale).fit(X, one_hot(y, unique_labels(y)))
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "pls_")
        return self.pls_.transform(check_array(X, dtype=np.float64))
