"""Per-fold PCA from one Gram matrix equals scikit-learn's PCA fitted on each fold (up to sign)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.decomposition import PCA

from sensorbot.spectra.evaluation.fold_pca import fold_pca_scores
from sensorbot.spectra.evaluation.folds import LeaveOneGroupOutEvaluator, LeaveOneOutEvaluator
from sensorbot.spectra.features.pca import PCAFeatures

from .conftest import synthetic_spectra


@pytest.mark.parametrize(("variance", "n_components"), [(0.95, None), (0.8, None), (0.95, 5)])
@pytest.mark.parametrize("evaluator", [LeaveOneOutEvaluator(), LeaveOneGroupOutEvaluator(key="group")])
def test_fold_pca_equals_sklearn_per_fold(evaluator, variance: float, n_components: int | None) -> None:
    data = synthetic_spectra(seed=4)
    folds = evaluator.folds(data)
    ours = fold_pca_scores(data.intensities, folds, variance, n_components)
    assert len({f.train.size for f in folds}) >= 1
    counts = set()
    for fold, scores in zip(folds, ours, strict=True):
        ref = PCA(n_components=n_components or variance, svd_solver="full").fit(data.intensities[fold.train])
        assert scores.n_components == ref.n_components_
        counts.add(scores.n_components)
        np.testing.assert_allclose(scores.explained_variance_ratio, ref.explained_variance_ratio_, rtol=1e-9)
        for mine, theirs in (
            (scores.train, ref.transform(data.intensities[fold.train])),
            (scores.test, ref.transform(data.intensities[fold.test])),
        ):
            # same subspace: every component equal up to its sign
            signs = np.sign(np.sum(mine * theirs, axis=0))
            assert np.all(signs != 0)
            np.testing.assert_allclose(mine, theirs * signs, atol=1e-8 * np.abs(theirs).max())


def test_fold_pca_orientation_matches_pca_feature() -> None:
    data = synthetic_spectra(seed=5)
    folds = LeaveOneGroupOutEvaluator(key="group").folds(data)
    for fold, scores in zip(folds, fold_pca_scores(data.intensities, folds), strict=True):
        fitted = PCAFeatures().fit(data.intensities[fold.train])
        np.testing.assert_allclose(scores.test, fitted.transform(data.intensities[fold.test]), atol=1e-8)


def test_fold_pca_too_many_components_is_a_clear_error() -> None:
    data = synthetic_spectra(sizes=(4, 4, 4))
    folds = LeaveOneOutEvaluator().folds(data)
    with pytest.raises(ValueError, match="allow at most 11 components"):
        fold_pca_scores(data.intensities, folds, n_components=12)
