"""``raman_baseline``: the first vertical slice — load, bin, PCA + classifier, metadata split, accuracy.

Seed §3.5.4 (bin to a common axis), §3.5.4.1 (PCA scores into a classifier). The full components
(preprocessing chains, leave-one-out, model bundles) live in the classification experiments; this one
stays small so ``make run`` does real work on the embedded RaMPP data from day one.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Annotated, ClassVar, Literal

import numpy as np
from sklearn.metrics import accuracy_score, balanced_accuracy_score
from sklearn.pipeline import Pipeline

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.reporting import log_leaks
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared
from sensorbot.spectra.binning import resample
from sensorbot.spectra.evaluation.leaks import DEFAULT_TOLERANCE, find_leaks, spectrum_ids

log = logging.getLogger(__name__)


@EXPERIMENT.register("raman_baseline")
@declared
class RamanBaseline(Experiment):
    """Train PCA + classifier on spectra matching ``train``, test on those matching ``test``.

    ``train``/``test`` map metadata fields to accepted values (e.g. ``{water: [FW, ref]}``); the two
    selections must not overlap. Spectra are resampled to ``start``..``stop`` cm⁻¹ every ``step`` cm⁻¹.

    Leak check (:mod:`sensorbot.spectra.evaluation.leaks`): test spectra identical or near-identical
    (relative distance ≤ ``leak_tolerance``) to a training spectrum are listed in ``leaks.tsv``;
    ``leaks: exclude`` (default) scores ``accuracy``/``balanced_accuracy`` without them, ``keep`` with
    them; both figures are always logged (``*_with_leaks``, ``*_without_leaks``).
    """

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
        "feature": "feature",
        "classifier": "classifier",
    }

    train: dict[str, list[str]]
    test: dict[str, list[str]]
    start: Annotated[float, Unit("cm⁻¹")] = 200.0
    stop: Annotated[float, Unit("cm⁻¹")] = 3400.0
    step: Annotated[float, Gt(0), Unit("cm⁻¹")] = 2.0
    mode: str = "interpolate"
    leaks: Annotated[
        Literal["exclude", "keep"], Doc("test spectra that are copies of training spectra (RaMPP has two)")
    ] = "exclude"
    leak_tolerance: Annotated[float, Ge(0), Doc("relative distance below which two spectra are copies")] = (
        DEFAULT_TOLERANCE
    )

    def run(self, ctx: RunContext) -> dict[str, float]:
        data = ctx.build("dataset").load()
        axis, X, report = resample(data.wavenumbers, data.intensities, self.start, self.stop, self.step, mode=self.mode)
        if report.refused:
            log.warning("binning: %s", report.summary())
        data = data.subset(report.kept)
        train_mask = data.where(**self.train)
        test_mask = data.where(**self.test)
        if not train_mask.any() or not test_mask.any():
            raise ConfigError(
                f"task.train/task.test: selection is empty (train {int(train_mask.sum())}, "
                f"test {int(test_mask.sum())} spectra) for train={self.train}, test={self.test}."
            )
        if (train_mask & test_mask).any():
            raise ConfigError("task.train/task.test overlap: a spectrum may not be in both.")
        ctx.log_dataset(data.subset(np.flatnonzero(train_mask)), "dataset.train", context="training")
        ctx.log_dataset(data.subset(np.flatnonzero(test_mask)), "dataset.test", context="test")
        model = Pipeline([("feature", ctx.build("feature")), ("classifier", ctx.build("classifier"))])
        model.fit(X[train_mask], data.labels[train_mask])
        predicted = model.predict(X[test_mask])
        truth = data.labels[test_mask]
        train_idx, test_idx = np.flatnonzero(train_mask), np.flatnonzero(test_mask)
        leaks = find_leaks(X, [(train_idx, test_idx)], spectrum_ids(data), self.leak_tolerance)
        leak_metrics = log_leaks(ctx, leaks)
        clean = ~np.isin(test_idx, leaks.leaked_test)
        scored = clean if self.leaks == "exclude" else np.ones_like(clean)
        metrics = {
            "accuracy": _score(accuracy_score, truth[scored], predicted[scored]),
            "balanced_accuracy": _score(balanced_accuracy_score, truth[scored], predicted[scored]),
            "n_train": float(train_mask.sum()),
            "n_test": float(scored.sum()),
            "n_points": float(axis.size),
            **leak_metrics,
        }
        for suffix, rows in (("_with_leaks", np.ones_like(clean)), ("_without_leaks", clean)):
            metrics[f"accuracy{suffix}"] = _score(accuracy_score, truth[rows], predicted[rows])
            metrics[f"balanced_accuracy{suffix}"] = _score(balanced_accuracy_score, truth[rows], predicted[rows])
        if leaks.leaked_test.size:
            log.warning(
                "accuracy %.4f with the %d leaked test spectra, %.4f without; task.leaks=%s scores %s them",
                metrics["accuracy_with_leaks"], leaks.leaked_test.size, metrics["accuracy_without_leaks"],
                self.leaks, "without" if self.leaks == "exclude" else "with",
            )  # fmt: skip
        for label in sorted(set(truth[scored])):
            rows = scored & (truth == label)
            metrics[f"accuracy.{label}"] = float(np.mean(predicted[rows] == label))
        table = "\n".join(
            [
                "index\ttrue\tpredicted\tleaked",
                *(
                    f"{i}\t{t}\t{p}\t{str(not c).lower()}"
                    for i, t, p, c in zip(test_idx, truth, predicted, clean, strict=True)
                ),
            ]
        )
        ctx.log_text(table + "\n", "predictions.tsv")
        ctx.log_text(report.summary() + "\n", "binning_report.txt")
        model_uri = ctx.log_sklearn_model(model, "model")
        log.info("model logged at %s", model_uri)
        return metrics


def _score(score: Callable[[np.ndarray, np.ndarray], float], truth: np.ndarray, predicted: np.ndarray) -> float:
    """``score`` of the predictions, NaN when nothing is left to score."""
    return float(score(truth, predicted)) if truth.size else float("nan")
