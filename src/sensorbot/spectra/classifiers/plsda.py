"""PLS-DA: partial least squares regression onto one-hot class indicators (cheap extra, issue 5)."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.cross_decomposition import PLSRegression
from sklearn.utils.multiclass import unique_labels
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, declared


def one_hot(y: np.ndarray, classes: np.ndarray) -> np.ndarray:
    return (np.asarray(y)[:, None] == classes[None, :]).astype(np.float64)


@CLASSIFIER.register("plsda")
@declared
class PLSDAClassifier(ClassifierMixin, BaseEstimator):
    """PLS regression of one-hot labels on the features; the class is the largest predicted indicator.

    ``predict_proba`` clips the predicted indicators to [0, 1] and rescales each row to sum to 1 (a
    common PLS-DA convention; they are scores, not calibrated probabilities). ``n_components`` is
    capped by the data at fit time with a clear error.
    """

    n_components: Annotated[int, Ge(1), Doc("PLS latent variables")] = 5
    scale: Annotated[bool, Doc("standardise every feature before the regression")] = False

    def fit(self, X: np.ndarray, y: np.ndarray) -> PLSDAClassifier:
        X, y = check_X_y(X, y, dtype=np.float64)
        self.classes_ = unique_labels(y)
        limit = min(X.shape[0] - 1, X.shape[1])
        if self.n_components > limit:
            raise ValueError(
                f"plsda: n_components={self.n_components} but {X.shape[0]} spectra × {X.shape[1]} features "
                f"allow at most {limit}"
            )
        self.pls_ = PLSRegression(n_components=self.n_components, scale=self.scale).fit(X, one_hot(y, self.classes_))
        self.n_features_in_ = X.shape[1]
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "pls_")
        return self.pls_.predict(check_array(X, dtype=np.float64))

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[np.argmax(self.decision_function(X), axis=1)]

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        scores = np.clip(self.decision_function(X), 0.0, 1.0)
        total = scores.sum(axis=1, keepdims=True)
        uniform = np.full_like(scores, 1.0 / scores.shape[1])
        return np.divide(scores, total, out=uniform, where=total > 0)
