"""``raman_evaluate``: cross-validate preprocessing + features + classifier with any evaluator (seed §3.5.4).

Everything comes from the config: ``dataset``, ``preprocess``, ``feature``, ``classifier``,
``evaluator`` (``leave_one_out``, ``leave_one_group_out`` on a metadata key, ``split``,
``stratified_kfold``, ``group_kfold``, or ``nested``: tuning inside every outer fold). Logs accuracy,
balanced accuracy, per-group accuracy (the seed's Tables 3.2–3.4), confusion matrix, per-spectrum
predictions with confidence (``predictions.tsv``), pie charts per group (Figure 3.5) and timings.
"""

from __future__ import annotations

import logging
from typing import Annotated, ClassVar

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.reporting import build_pipeline, component_title, log_evaluation, log_nested
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.classification import Selection, evaluate
from sensorbot.spectra.evaluation.folds import Evaluator
from sensorbot.spectra.evaluation.nested import NestedEvaluator

log = logging.getLogger(__name__)


@EXPERIMENT.register("raman_evaluate")
@declared
class RamanEvaluate(Selection, Experiment):
    """Cross-validated classification of the selected spectra.

    ``select``/``exclude`` (metadata filters), ``label_key`` (class from a metadata field),
    ``relabel`` (merge or rename classes) and ``resample`` (common axis, cm⁻¹) choose the spectra and
    labels (see :mod:`sensorbot.spectra.classification`); ``fast: false`` turns off the exact
    shortcuts (Gram-matrix fold PCA, batched MLP) and refits clones fold by fold.
    """

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
        "preprocess": "pipeline",
        "feature": "feature",
        "classifier": "classifier",
        "evaluator": "evaluator",
    }

    fast: Annotated[bool, Doc("exact shortcuts (Gram-matrix fold PCA, batched MLP); false: plain per-fold refits")] = (
        True
    )

    def evaluator(self, ctx: RunContext) -> Evaluator:
        return ctx.build("evaluator")

    def run(self, ctx: RunContext) -> dict[str, float]:
        data = self.selected(ctx.build("dataset").load())
        evaluator = self.evaluator(ctx)
        title = component_title(ctx)
        log.info("%s: %d spectra, classes %s, evaluator %s", title, len(data), data.classes, evaluator.kind)
        if isinstance(evaluator, NestedEvaluator):
            metrics = log_nested(ctx, evaluator, data, title, self.fast)
            log.info(
                "nested %s: outer accuracy %.4f, balanced %.4f over %d folds",
                title,
                metrics["accuracy"],
                metrics["balanced_accuracy"],
                int(metrics["n_folds"]),
            )
            return metrics
        result, prepared, failures = evaluate(
            data, build_pipeline(ctx), ctx.build("feature"), ctx.build("classifier"), evaluator, self.fast
        )
        metrics = log_evaluation(ctx, result, prepared, failures, title)
        log.info(
            "%s %s: accuracy %.4f, balanced %.4f over %d spectra in %d folds (%.3f s)",
            title,
            evaluator.kind,
            metrics["accuracy"],
            metrics["balanced_accuracy"],
            int(metrics["n_spectra_tested"]),
            int(metrics["n_folds"]),
            metrics["time_total_s"],
        )
        return metrics
