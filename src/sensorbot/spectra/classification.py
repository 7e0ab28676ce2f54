"""Shared steps of the classification experiments (``raman_loo``, ``raman_evaluate``, ``raman_train``,
``raman_classify``): choose spectra and labels, preprocess, evaluate (the experiments log the results,
:mod:`sensorbot.experiments.reporting`).

Selection and labels (task keys, all optional): ``select`` keeps spectra whose metadata match
(``{water: [FW, ref]}``; ``label`` selects by class); ``exclude`` drops matches; ``label_key`` takes
the class from a metadata field instead of the dataset's label; ``relabel`` maps classes to new
names (merging, e.g. ``{Adenom: abnormal, Karzinom: abnormal}``). ``resample`` (``{start, stop,
step, mode}``, cm⁻¹) bins spectra to a common axis first.

Per-spectrum preprocessing (every built-in step processes each spectrum on its own) is applied once
to all spectra; everything after it — features (PCA) and classifier — is refit on every fold, as
the seed's leave-one-out does. A pipeline with a step that learns from its training batch is refit
per fold instead. Spectra that fail preprocessing are dropped from the evaluation and listed in the
``preprocessing_failures.tsv`` artifact (metric ``n_preprocessing_failures``).
"""

from __future__ import annotations

import logging
from typing import Annotated, Any

import numpy as np

from sensorbot.registry import ConfigError
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.binning import resample
from sensorbot.spectra.evaluation.engine import CrossValidation, cross_validate
from sensorbot.spectra.evaluation.folds import Evaluator, Fold
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.preprocessing.base import PreprocessStep
from sensorbot.spectra.preprocessing.pipeline import Pipeline

log = logging.getLogger(__name__)


@declared
class Selection:
    """Which spectra and which labels an experiment uses (see the module docstring): the parameters every
    spectra experiment shares, declared once; an experiment inherits them."""

    select: Annotated[dict[str, Any] | None, Doc("metadata filter, e.g. {water: [FW, ref]}; label selects classes")] = (
        None
    )
    exclude: dict[str, Any] | None = None
    label_key: Annotated[
        str | None, Doc("take the classes from this metadata field instead of the dataset's labels")
    ] = None
    relabel: Annotated[
        dict[str, str] | None, Doc("rename or merge classes, e.g. {Adenom: abnormal, Karzinom: abnormal}")
    ] = None
    resample: Annotated[
        dict[str, Any] | None, Doc("{start, stop, step, mode} in cm^-1: bin to a common axis first")
    ] = None

    def selected(self, data: SpectralSet, where: str = "task") -> SpectralSet:
        """The selected spectra with their (re)labels, on the common axis if ``resample`` is set."""
        if self.label_key:
            if self.label_key not in data.metadata.columns:
                raise ConfigError(
                    f"{where}.label_key: no metadata field {self.label_key!r}; fields: "
                    f"{', '.join(map(str, data.metadata.columns))}"
                )
            data = SpectralSet(
                data.wavenumbers, data.intensities, data.metadata[self.label_key].astype(str), data.metadata
            )
        mask = np.ones(len(data), dtype=bool)
        try:
            if self.select:
                mask &= data.where(**self.select)
            if self.exclude:
                mask &= ~data.where(**self.exclude)
        except KeyError as exc:
            raise ConfigError(f"{where}.select/exclude: {exc.args[0]}") from None
        if not mask.any():
            raise ConfigError(
                f"{where}: select={self.select} exclude={self.exclude} leaves no spectra "
                f"(classes present: {data.classes})"
            )
        data = data.subset(mask)
        if self.relabel:
            mapping = {str(k): str(v) for k, v in self.relabel.items()}
            data.labels = np.array([mapping.get(lbl, lbl) for lbl in data.labels])
        if self.resample:
            params = dict(self.resample)
            axis, X, report = resample(data.wavenumbers, data.intensities, **params)
            if report.refused:
                log.warning("resample: %s", report.summary())
            data = SpectralSet(axis, X, data.labels[report.kept], data.metadata.iloc[report.kept])
        return data


def pipeline_learns(pipeline: Pipeline | None) -> bool:
    """Whether any step learns from its training batch (overrides ``_fit``), so must be refit per fold."""
    if pipeline is None:
        return False
    return any(type(step)._fit is not PreprocessStep._fit for step in pipeline.steps_)


def preprocess_once(pipeline: Pipeline | None, data: SpectralSet) -> tuple[SpectralSet, dict[int, str]]:
    """Preprocess all spectra (per-spectrum steps); failed spectra are dropped and returned with reasons."""
    if pipeline is None or len(pipeline) == 0:
        return data, {}
    X, axis = pipeline.fit_transform(data.intensities, data.wavenumbers)
    failures = dict(pipeline.failures_)
    good = np.isfinite(X).all(axis=1)
    for i in np.flatnonzero(~good):
        failures.setdefault(int(i), "NaN or inf after preprocessing")
    kept = np.flatnonzero(good)
    return SpectralSet(axis, X[kept], data.labels[kept], data.metadata.iloc[kept]), failures


def evaluate(
    data: SpectralSet,
    pipeline: Pipeline | None,
    feature: Any,
    classifier: Any,
    evaluator: Evaluator,
    fast: bool = True,
) -> tuple[CrossValidation, SpectralSet, dict[int, str]]:
    """Cross-validate preprocessing + feature + classifier over the evaluator's folds.

    Returns the result (indices refer to the returned spectral set, i.e. after dropping spectra
    that failed preprocessing), that set, and the failures (indices into ``data``).
    """
    if not pipeline_learns(pipeline):
        prepared, failures = preprocess_once(pipeline, data)
        folds = evaluator.folds(prepared)
        return (
            cross_validate(prepared.intensities, prepared.labels, folds, feature, classifier, fast),
            prepared,
            failures,
        )
    return _evaluate_refitting_preprocessing(data, pipeline, feature, classifier, evaluator, fast)


def _evaluate_refitting_preprocessing(
    data: SpectralSet, pipeline: Pipeline, feature: Any, classifier: Any, evaluator: Evaluator, fast: bool
) -> tuple[CrossValidation, SpectralSet, dict[int, str]]:
    """The slow path: the preprocessing pipeline is fitted on each fold's training spectra."""
    from sklearn.base import clone

    folds = evaluator.folds(data)
    parts = []
    for fold in folds:
        fitted = clone(pipeline)
        X_train, _ = fitted.fit_transform(data.intensities[fold.train], data.wavenumbers)
        X_test, _ = fitted.transform(data.intensities[fold.test], data.wavenumbers)
        X = np.vstack([X_train, X_test])
        labels = np.concatenate([data.labels[fold.train], data.labels[fold.test]])
        local = Fold(np.arange(fold.train.size), fold.train.size + np.arange(fold.test.size), fold.name)
        parts.append((fold, cross_validate(X, labels, [local], feature, classifier, fast)))
    classes = np.unique(data.labels)
    n = len(data)
    merged = CrossValidation(
        classes=classes,
        labels=data.labels.astype(str),
        predicted=np.full(n, "", dtype=object),
        probabilities=np.full((n, classes.size), np.nan),
        fold_of=np.full(n, -1),
        folds=folds,
        n_features=np.array([r.n_features[0] for _, r in parts]),
        seconds={k: sum(r.seconds[k] for _, r in parts) for k in parts[0][1].seconds},
    )
    for i, (fold, r) in enumerate(parts):
        local_test = r.folds[0].test
        merged.predicted[fold.test] = r.predicted[local_test]
        cols = np.searchsorted(classes, r.classes)
        merged.probabilities[np.ix_(fold.test, cols)] = r.probabilities[local_test]
        merged.probabilities[fold.test] = np.nan_to_num(merged.probabilities[fold.test])
        merged.fold_of[fold.test] = i
        merged.missing_class_folds += r.missing_class_folds
    merged.predicted = merged.predicted.astype(str)
    return merged, data, {}
