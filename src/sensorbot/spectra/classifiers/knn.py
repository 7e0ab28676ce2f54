"""k-nearest-neighbour classification (seed §2.2.3.1), scikit-learn's implementation."""

from __future__ import annotations

from typing import Annotated, Literal

from sklearn.neighbors import KNeighborsClassifier

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, declared


@CLASSIFIER.register("knn")
@declared
class KNNClassifier(KNeighborsClassifier):
    """kNN on the feature space (e.g. PCA scores); Euclidean distance by default as in the seed."""

    n_neighbors: Annotated[int, Ge(1), Doc("training spectra that vote")] = 1
    weights: Literal["uniform", "distance"] = "uniform"
    metric: str = "euclidean"
