"""Feature and classifier components against scikit-learn (the oracle they wrap) and skops round trips."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
import skops.io
from sklearn.decomposition import PCA
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline

from sensorbot.declared_defaults import load_option
from sensorbot.registry import CLASSIFIER, FEATURE, ConfigError, build

REPO = Path(__file__).resolve().parents[2]


def three_groups(seed: int = 0, n: int = 30, p: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """Three overlapping groups of smooth synthetic 'spectra' (Gaussian bands + noise)."""
    rng = np.random.default_rng(seed)
    axis = np.linspace(0, 1, p)
    bands = np.exp(-(((axis[None, :] - np.array([[0.3], [0.5], [0.7]])) / 0.05) ** 2))
    labels = np.repeat(np.array(["A", "B", "C"]), n)
    X = rng.normal(0, 0.4, (3 * n, p)) + 0.6 * bands[np.repeat(np.arange(3), n)]
    X += rng.normal(0, 1, (3 * n, 1)) * bands[1]
    return X, labels


def test_pca_variance_matches_sklearn_float_threshold() -> None:
    X, _ = three_groups()
    ours = build(FEATURE, {"name": "pca", "variance": 0.9}).fit(X)
    ref = PCA(n_components=0.9, svd_solver="full").fit(X)
    assert ours.n_components_ == ref.n_components_
    assert ours.explained_variance_ratio_.sum() >= 0.9
    assert ours.explained_variance_ratio_[:-1].sum() < 0.9
    np.testing.assert_allclose(np.abs(ours.transform(X)), np.abs(ref.transform(X)), atol=1e-10)


def test_pca_fixed_components_and_too_many() -> None:
    X, _ = three_groups(n=5)
    assert build(FEATURE, {"name": "pca", "n_components": 4}).fit(X).transform(X).shape == (15, 4)
    with pytest.raises(ValueError, match="at most 15 components"):
        build(FEATURE, {"name": "pca", "n_components": 16}).fit(X)
    with pytest.raises(ConfigError, match="variance"):
        build(FEATURE, {"name": "pca", "variance": 1.5}, where="feature", source="conf/feature/pca.yaml")


@pytest.mark.parametrize(
    ("node", "reference"),
    [({"name": "lda"}, LinearDiscriminantAnalysis()), ({"name": "knn"}, KNeighborsClassifier(1))],
)
def test_classifiers_equal_sklearn_in_pipeline(node: dict, reference: object) -> None:
    X, y = three_groups(seed=1)
    ours = make_pipeline(build(FEATURE, "pca"), build(CLASSIFIER, node)).fit(X[::2], y[::2])
    ref = make_pipeline(PCA(0.95, svd_solver="full"), reference).fit(X[::2], y[::2])
    assert list(ours[-1].classes_) == ["A", "B", "C"]
    np.testing.assert_array_equal(ours.predict(X[1::2]), ref.predict(X[1::2]))
    np.testing.assert_allclose(ours.predict_proba(X[1::2]), ref.predict_proba(X[1::2]), atol=1e-9)


def test_lda_classification_scores_rank_like_predict() -> None:
    X, y = three_groups(seed=2)
    lda = build(CLASSIFIER, "lda").fit(X[:, :10], y)
    scores = lda.classification_scores(X[:, :10])
    assert scores.shape == (len(y), 3)
    np.testing.assert_array_equal(lda.classes_[scores.argmax(1)], lda.predict(X[:, :10]))


def test_conf_files_build() -> None:
    for group, registry in (("classifier", CLASSIFIER), ("feature", FEATURE)):
        for path in sorted((REPO / "conf" / group).glob("*.yaml")):
            build(registry, load_option(path), where=group, source=str(path))
    assert load_option(REPO / "conf/classifier/knn.yaml")["n_neighbors"] == 1


@pytest.mark.parametrize("classifier", ["lda", "knn"])
def test_skops_round_trip_predicts_identically(classifier: str) -> None:
    X, y = three_groups(seed=3)
    model = make_pipeline(build(FEATURE, "pca"), build(CLASSIFIER, classifier)).fit(X, y)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.skops"
        skops.io.dump(model, path)
        untrusted = skops.io.get_untrusted_types(file=path)
        assert all(t.startswith("sensorbot.") for t in untrusted)
        restored = skops.io.load(path, trusted=untrusted)
    np.testing.assert_array_equal(restored.predict_proba(X), model.predict_proba(X))
