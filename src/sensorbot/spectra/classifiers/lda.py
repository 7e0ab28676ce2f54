"""Linear discriminant analysis (seed §2.2.3.1, §3.5.4.1), scikit-learn's implementation."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, Gt, Le, declared


@CLASSIFIER.register("lda")
@declared
class LDAClassifier(LinearDiscriminantAnalysis):
    """LDA with typed parameters; ``classification_scores`` gives one score per group.

    ``solver`` and ``shrinkage`` are scikit-learn's (shrinkage only with ``lsqr``/``eigen``);
    ``priors`` are class prior probabilities in the order of the sorted class names (default: the
    class frequencies of the training set).
    """

    solver: Literal["svd", "lsqr", "eigen"] = "svd"
    shrinkage: Annotated[float, Ge(0), Le(1)] | Literal["auto"] | None = None
    priors: list[float] | None = None
    tol: Annotated[float, Gt(0), Doc("rank threshold of the svd solver")] = 1e-4

    def check_relations(self) -> None:
        if self.shrinkage is not None and self.solver == "svd":
            raise ValueError("lda: shrinkage needs solver 'lsqr' or 'eigen' (the svd solver has none)")

    def classification_scores(self, X: np.ndarray) -> np.ndarray:
        """Per-group classification scores ``(n, n_classes)``, columns in ``classes_`` order.

        The seed assigns a spectrum to the group with the highest classification-function score.
        Fisher's classification functions differ from the log posterior probabilities only by a
        per-spectrum constant, so the log posteriors are returned (same ranking, also for two groups,
        where scikit-learn's ``decision_function`` collapses to one column).
        """
        return self.predict_log_proba(X)
