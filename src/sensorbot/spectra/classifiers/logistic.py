"""Multinomial logistic regression, scikit-learn's implementation (cheap extra, issue 5)."""

from __future__ import annotations

from typing import Literal

from sklearn.linear_model import LogisticRegression

from sensorbot.registry import CLASSIFIER


@CLASSIFIER.register("logistic")
class LogisticClassifier(LogisticRegression):
    """L2-regularised logistic regression (``C`` is the inverse regularisation strength)."""

    def __init__(
        self,
        C: float = 1.0,
        class_weight: Literal["balanced"] | None = None,
        max_iter: int = 1000,
        tol: float = 1e-4,
    ) -> None:
        if C <= 0:
            raise ValueError(f"logistic: C must be > 0, got {C}")
        super().__init__(C=C, class_weight=class_weight, max_iter=max_iter, tol=tol)
