"""k-nearest-neighbour classification (seed §2.2.3.1), scikit-learn's implementation."""

from __future__ import annotations

from typing import Literal

from sklearn.neighbors import KNeighborsClassifier

from sensorbot.registry import CLASSIFIER


@CLASSIFIER.register("knn")
class KNNClassifier(KNeighborsClassifier):
    """kNN on the feature space (e.g. PCA scores); Euclidean distance by default as in the seed."""

    def __init__(
        self,
        n_neighbors: int = 1,
        weights: Literal["uniform", "distance"] = "uniform",
        metric: str = "euclidean",
    ) -> None:
        if n_neighbors < 1:
            raise ValueError(f"knn: n_neighbors must be ≥ 1, got {n_neighbors}")
        super().__init__(n_neighbors=n_neighbors, weights=weights, metric=metric)
