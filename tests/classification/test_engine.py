"""Cross-validation engine against scikit-learn's cross_val_predict, and fast paths against plain loops."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.calibration import CalibratedClassifierCV
from sklearn.decomposition import PCA
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.model_selection import LeaveOneGroupOut, LeaveOneOut, StratifiedKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.svm import SVC

from sensorbot.registry import CLASSIFIER, EVALUATOR, ConfigError, build
from sensorbot.spectra.evaluation.engine import cross_validate
from sensorbot.spectra.evaluation.folds import LeaveOneGroupOutEvaluator, LeaveOneOutEvaluator, SplitEvaluator
from sensorbot.spectra.features.pca import PCAFeatures

from .conftest import synthetic_spectra


@pytest.mark.parametrize(
    ("name", "reference"), [("lda", LinearDiscriminantAnalysis()), ("svm", SVC())], ids=["lda", "svm"]
)
def test_leave_one_out_equals_cross_val_predict(name: str, reference: object) -> None:
    data = synthetic_spectra()
    result = cross_validate(
        data.intensities, data.labels, LeaveOneOutEvaluator().folds(data), PCAFeatures(), build(CLASSIFIER, name)
    )
    expected = cross_val_predict(
        make_pipeline(PCA(0.95, svd_solver="full"), reference), data.intensities, data.labels, cv=LeaveOneOut()
    )
    np.testing.assert_array_equal(result.predicted, expected)
    # the synthetic groups overlap: the comparison covers misclassified spectra too
    assert 0.5 < np.mean(expected == data.labels) < 1.0


def test_leave_one_group_out_equals_cross_val_predict_lda() -> None:
    data = synthetic_spectra(seed=2)
    groups = data.metadata["group"].to_numpy()
    result = cross_validate(
        data.intensities,
        data.labels,
        LeaveOneGroupOutEvaluator(key="group").folds(data),
        PCAFeatures(),
        build(CLASSIFIER, "lda"),
    )
    expected = cross_val_predict(
        make_pipeline(PCA(0.95, svd_solver="full"), LinearDiscriminantAnalysis()),
        data.intensities,
        data.labels,
        cv=LeaveOneGroupOut(),
        groups=groups,
    )
    np.testing.assert_array_equal(result.predicted, expected)


def test_svm_probabilities_equal_calibrated_classifier_cv() -> None:
    data = synthetic_spectra(sizes=(20, 20, 20))
    X = PCAFeatures(n_components=4).fit_transform(data.intensities)
    ours = build(CLASSIFIER, "svm").fit(X, data.labels)
    ref = CalibratedClassifierCV(
        SVC(), method="sigmoid", cv=StratifiedKFold(5, shuffle=True, random_state=0), ensemble=False
    ).fit(X, data.labels)
    np.testing.assert_allclose(ours.predict_proba(X), ref.predict_proba(X), atol=1e-6)
    np.testing.assert_array_equal(ours.predict(X), SVC().fit(X, data.labels).predict(X))


@pytest.mark.parametrize("name", ["lda", "knn", "svm", "logistic", "plsda"])
def test_fast_path_equals_plain_loop(name: str) -> None:
    data = synthetic_spectra(seed=3)
    folds = LeaveOneGroupOutEvaluator(key="group").folds(data)
    clf = build(CLASSIFIER, name if name != "plsda" else {"name": "plsda", "n_components": 3})
    fast = cross_validate(data.intensities, data.labels, folds, PCAFeatures(), clf)
    slow = cross_validate(data.intensities, data.labels, folds, PCAFeatures(), clf, fast=False)
    np.testing.assert_array_equal(fast.predicted, slow.predicted)
    np.testing.assert_allclose(fast.probabilities, slow.probabilities, atol=1e-7)


@pytest.mark.parametrize(
    "evaluator", [LeaveOneOutEvaluator(), LeaveOneGroupOutEvaluator(key="group")], ids=["loo", "logo"]
)
def test_batched_mlp_folds_equal_sequential_folds(evaluator) -> None:
    """All folds trained as one batched network == each fold trained on its own (same init)."""
    data = synthetic_spectra(sizes=(8, 9, 10), seed=6)
    folds = evaluator.folds(data)
    mlp = build(CLASSIFIER, {"name": "mlp", "epochs": 60, "learning_rate": 0.05})
    feature = PCAFeatures(variance=0.9)
    batched = cross_validate(data.intensities, data.labels, folds, feature, mlp)
    sequential = cross_validate(data.intensities, data.labels, folds, feature, mlp, fast=False)
    assert len(set(batched.n_features.tolist())) > 1 or len({f.train.size for f in folds}) > 1
    np.testing.assert_array_equal(batched.predicted, sequential.predicted)
    np.testing.assert_allclose(batched.probabilities, sequential.probabilities, rtol=1e-9, atol=1e-12)


def test_batched_mlp_differs_from_other_initialisation() -> None:
    """The equality above is not vacuous: another seed changes the per-fold probabilities."""
    data = synthetic_spectra(sizes=(8, 9, 10), seed=6)
    folds = LeaveOneOutEvaluator().folds(data)
    runs = [
        cross_validate(
            data.intensities,
            data.labels,
            folds,
            PCAFeatures(variance=0.9),
            build(CLASSIFIER, {"name": "mlp", "epochs": 60, "seed": s}),
        )
        for s in (0, 1)
    ]
    assert np.abs(runs[0].probabilities - runs[1].probabilities).max() > 1e-3


def test_grouped_evaluation_never_leaks_a_group() -> None:
    data = synthetic_spectra(sizes=(30, 30, 30), seed=7, n_groups=9)
    groups = data.metadata["group"].to_numpy()
    folds = LeaveOneGroupOutEvaluator(key="group").folds(data)
    tested = np.concatenate([f.test for f in folds])
    assert sorted(tested.tolist()) == list(range(len(data)))
    for fold in folds:
        assert set(groups[fold.train]).isdisjoint(groups[fold.test])
        assert len(set(groups[fold.test])) == 1
    split = SplitEvaluator(key="group", train=["g0", "g1", "g2"], test=["g3"]).folds(data)[0]
    assert set(groups[split.train]) == {"g0", "g1", "g2"} and set(groups[split.test]) == {"g3"}
    result = cross_validate(data.intensities, data.labels, [split], PCAFeatures(), build(CLASSIFIER, "lda"))
    assert result.tested.sum() == split.test.size and (result.fold_of[split.train] == -1).all()


def test_stratified_kfold_keeps_every_spectrum_once() -> None:
    data = synthetic_spectra(sizes=(10, 10, 10))
    folds = build(EVALUATOR, {"name": "stratified_kfold", "n_splits": 5}).folds(data)
    assert sorted(np.concatenate([f.test for f in folds]).tolist()) == list(range(30))


def test_single_spectrum_class_under_loo() -> None:
    data = synthetic_spectra(sizes=(10, 10, 1))
    with pytest.raises(ConfigError, match="single spectrum"):
        LeaveOneOutEvaluator().folds(data)
    folds = LeaveOneOutEvaluator(missing_class="allow").folds(data)
    result = cross_validate(data.intensities, data.labels, folds, PCAFeatures(), build(CLASSIFIER, "lda"))
    assert result.missing_class_folds == 1
    assert result.predicted[-1] != "C"


def test_nan_reaching_a_classifier_is_named() -> None:
    data = synthetic_spectra()
    X = data.intensities.copy()
    X[4, 10] = np.nan
    with pytest.raises(ValueError, match=r"rows \[4\]"):
        cross_validate(X, data.labels, LeaveOneOutEvaluator().folds(data), PCAFeatures(), build(CLASSIFIER, "lda"))


def test_unknown_group_key_lists_fields() -> None:
    with pytest.raises(ConfigError, match="available fields: label, group, name"):
        LeaveOneGroupOutEvaluator(key="mouse").folds(synthetic_spectra())
