"""Multinomial logistic regression, scikit-learn's implementation (cheap extra, issue 5)."""

from __future__ import annotations

from typing import Annotated, Literal

from sklearn.linear_model import LogisticRegression

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, Gt, declared


@CLASSIFIER.register("logistic")
@declared
class LogisticClassifier(LogisticRegression):
    """L2-regularised logistic regression (``C`` is the inverse regularisation strength)."""

    C: Annotated[float, Gt(0), Doc("inverse regularisation strength")] = 1.0
    class_weight: Literal["balanced"] | None = None
    max_iter: Annotated[int, Ge(1)] = 1000
    tol: Annotated[float, Gt(0), Doc("stopping tolerance of the solver")] = 1e-4
