"""Support vector machine classification (seed §3.5.4.1), scikit-learn's SVC (libsvm)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import StratifiedKFold
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, Gt, declared


@CLASSIFIER.register("svm")
@declared
class SVMClassifier(ClassifierMixin, BaseEstimator):
    """Multi-class SVC (one-vs-one inside libsvm) with a selectable kernel and calibrated confidences.

    ``predict`` is the SVC fitted on all training spectra (identical to ``sklearn.svm.SVC`` with the
    same parameters). With ``probability`` (default), ``predict_proba`` comes from Platt (sigmoid)
    scaling of each class's one-vs-rest decision value, fitted on out-of-fold decision values of an
    internal stratified ``calibration_folds``-fold split seeded by ``random_state``, then normalised
    (the method of scikit-learn's ``CalibratedClassifierCV(method="sigmoid", ensemble=False)``, which
    replaces the deprecated ``SVC(probability=True)``). When a class has fewer spectra than two folds
    need, or with ``probability: false``, the predicted class gets probability 1. ``gamma`` is
    ``scale`` (1 / (n_features · Var X)), ``auto`` (1 / n_features) or a number.
    """

    C: Annotated[float, Gt(0), Doc("inverse regularisation strength")] = 1.0
    kernel: Literal["linear", "poly", "rbf", "sigmoid"] = "rbf"
    degree: Annotated[int, Doc("degree of the poly kernel")] = 3
    gamma: Annotated[float | Literal["scale", "auto"], Doc("kernel coefficient (rbf, poly, sigmoid)")] = "scale"
    coef0: Annotated[float, Doc("independent term of the poly and sigmoid kernels")] = 0.0
    class_weight: Literal["balanced"] | None = None
    probability: Annotated[bool, Doc("Platt-calibrated predict_proba")] = True
    calibration_folds: Annotated[int, Ge(2), Doc("internal folds of the Platt calibration")] = 5
    random_state: Annotated[int, Doc("seed of the calibration split")] = 0

    def _svc(self) -> SVC:
        return SVC(
            C=self.C,
            kernel=self.kernel,
            degree=self.degree,
            gamma=self.gamma,
            coef0=self.coef0,
            class_weight=self.class_weight,
        )

    def fit(self, X: np.ndarray, y: np.ndarray) -> SVMClassifier:
        y = np.asarray(y)
        self.svc_ = self._svc().fit(X, y)
        self.classes_ = self.svc_.classes_
        self.n_features_in_ = self.svc_.n_features_in_
        self.platt_ = None
        _, counts = np.unique(y, return_counts=True)
        folds = min(self.calibration_folds, int(counts.min()))
        if self.probability and folds >= 2 and counts.size >= 2:
            X = np.asarray(X, dtype=np.float64)
            out_of_fold = np.empty((y.size, self.classes_.size))
            splitter = StratifiedKFold(folds, shuffle=True, random_state=self.random_state)
            for train, test in splitter.split(X, y):
                out_of_fold[test] = _ovr_decision(self._svc().fit(X[train], y[train]), X[test])
            self.platt_ = platt_scaling(out_of_fold, y[:, None] == self.classes_[None, :])
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "svc_")
        return self.svc_.decision_function(X)

    def predict(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "svc_")
        return self.svc_.predict(X)

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "svc_")
        if self.platt_ is not None:
            a, b = self.platt_
            p = 1.0 / (1.0 + np.exp(_ovr_decision(self.svc_, X) * a + b))
            return p / p.sum(axis=1, keepdims=True)
        predicted = self.svc_.predict(X)
        return (predicted[:, None] == self.classes_[None, :]).astype(np.float64)


def _ovr_decision(svc: SVC, X: np.ndarray) -> np.ndarray:
    """One decision value per class ``(n, n_classes)`` (two classes: ``-f, +f``)."""
    d = svc.decision_function(X)
    return np.column_stack([-d, d]) if d.ndim == 1 else d


def platt_scaling(f: np.ndarray, positive: np.ndarray, iterations: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Platt's sigmoid ``P = 1 / (1 + exp(A f + B))`` fitted per column by Newton's method.

    ``f`` ``(n, c)`` decision values, ``positive`` ``(n, c)`` booleans. Targets are smoothed as Platt
    (2000) and Lin et al. (2007) do, ``(N₊+1)/(N₊+2)`` and ``1/(N₋+2)``. Hand-written and vectorised
    over the columns because the scipy-based fit costs ~10 ms per class, once per fold of a
    leave-one-out; a two-parameter Newton iteration with step halving converges in a few steps.
    """
    n_pos = positive.sum(axis=0)
    n_neg = positive.shape[0] - n_pos
    t = np.where(positive, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))
    a = np.zeros(f.shape[1])
    b = np.log((n_neg + 1.0) / (n_pos + 1.0))

    def loss(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        z = f * a + b
        # -log-likelihood of t under P = sigmoid(-z), written stably
        return (np.logaddexp(0.0, z) * t + np.logaddexp(0.0, -z) * (1 - t)).sum(axis=0)

    current = loss(a, b)
    for _ in range(iterations):
        z = f * a + b
        p = 1.0 / (1.0 + np.exp(z))  # P(positive)
        r = t - p  # d loss / dz
        g_a, g_b = (r * f).sum(axis=0), r.sum(axis=0)
        w = p * (1 - p)
        h_aa, h_ab, h_bb = (w * f * f).sum(axis=0) + 1e-12, (w * f).sum(axis=0), w.sum(axis=0) + 1e-12
        det = h_aa * h_bb - h_ab**2
        step_a = (h_bb * g_a - h_ab * g_b) / det
        step_b = (h_aa * g_b - h_ab * g_a) / det
        scale = np.ones_like(a)
        for _ in range(30):
            trial = loss(a - scale * step_a, b - scale * step_b)
            worse = trial > current + 1e-12
            if not worse.any():
                break
            scale = np.where(worse, scale / 2, scale)
        a, b, previous = a - scale * step_a, b - scale * step_b, current
        current = loss(a, b)
        if np.all(np.abs(previous - current) <= 1e-10 * np.maximum(1.0, np.abs(current))):
            break
    return a, b
