"""What the spectra experiments write into their run: evaluation artifacts, leak checks, figures.

The domain packages compute (:mod:`sensorbot.spectra.evaluation`, :mod:`sensorbot.spectra.plots`) and
return tables, reports and figures; the functions here put them into the run through its
:class:`~sensorbot.experiments.base.RunContext` (run directory and MLflow), so that nothing below
``sensorbot.spectra`` needs the run context.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
from omegaconf import OmegaConf

from sensorbot.experiments.base import RunContext
from sensorbot.spectra.evaluation import results as tables
from sensorbot.spectra.evaluation.engine import CrossValidation
from sensorbot.spectra.evaluation.leaks import LeakReport, find_leaks, spectrum_ids
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.preprocessing.pipeline import Pipeline

if TYPE_CHECKING:  # matplotlib and the nested search load only in the runs that draw or nest (start-up time)
    from matplotlib.figure import Figure

    from sensorbot.spectra.evaluation.nested import NestedEvaluator
    from sensorbot.spectra.plots.base import GroupColors

log = logging.getLogger(__name__)


def save_figure(ctx: RunContext, figure: Figure, stem: str) -> list[Path]:
    """Log ``figure`` as ``figures/<stem>.png`` (run directory and MLflow) and ``figures/<stem>.svg``."""
    png = ctx.log_figure(figure, f"{stem}.png")
    # The PNG draw already laid the figure out; keeping those positions makes the SVG the same picture, faster.
    figure.set_layout_engine("none")
    svg = ctx.artifact_path(f"figures/{stem}.svg")
    figure.savefig(svg, bbox_inches="tight")
    ctx.log_artifact(svg, "figures")
    return [png, svg]


def log_evaluation_plots(
    ctx: RunContext,
    truth: Any,
    predicted: Any,
    classes: Sequence[str] | None = None,
    colors: GroupColors | None = None,
    prefix: str = "evaluation",
) -> list[Path]:
    """Log the standard plots of an evaluation (seed Fig. 3.5): ``<prefix>_confusion_matrix`` and
    ``<prefix>_pie_charts`` (see :func:`~sensorbot.spectra.plots.evaluation.evaluation_figures`), each as
    PNG and SVG under ``figures/``; returns the paths written (none when nothing was tested)."""
    from sensorbot.spectra.plots.evaluation import evaluation_figures

    paths: list[Path] = []
    for stem, figure in evaluation_figures(truth, predicted, classes, colors, prefix).items():
        paths += save_figure(ctx, figure, stem)
    return paths


def log_leaks(ctx: RunContext, report: LeakReport) -> dict[str, float]:
    """Write ``leaks.tsv`` (every pair), warn with the ids, and return the leak metrics."""
    if report.pairs.empty:
        log.info("leak check: %s", report.describe())
    else:
        log.warning("leak check: %s", report.describe())
    ctx.log_text(report.pairs.to_csv(sep="\t", index=False), "leaks.tsv")
    return report.metrics()


def log_evaluation(
    ctx: RunContext, result: CrossValidation, data: SpectralSet, failures: Mapping[int, str], title: str
) -> dict[str, float]:
    """Write the evaluation artifacts (predictions, confusion matrix, per-fold and per-group tables,
    failures, the leak check's ``leaks.tsv``), log the standard plots (confusion matrix and per-group
    pie charts, seed Fig. 3.5) and return the flat metrics (the leak check's included)."""
    metrics = tables.metrics(result)
    metrics["n_spectra"] = float(len(data) + len(failures))
    metrics["n_preprocessing_failures"] = float(len(failures))
    metrics["n_classes"] = float(result.classes.size)
    leaks = find_leaks(data.intensities, [(f.train, f.test) for f in result.folds], spectrum_ids(data))
    metrics.update(log_leaks(ctx, leaks))
    ctx.log_text(tables.predictions_frame(result, data.metadata).to_csv(sep="\t", index=False), "predictions.tsv")
    ctx.log_text(tables.confusion_frame(result).to_csv(sep="\t"), "confusion_matrix.tsv")
    ctx.log_text(tables.per_fold_frame(result).to_csv(sep="\t", index=False), "per_fold.tsv")
    ctx.log_text(tables.accuracy_table({title: result}), "accuracy_table.tsv")
    if failures:
        frame = pd.DataFrame({"index": list(failures), "reason": list(failures.values())})
        ctx.log_text(frame.to_csv(sep="\t", index=False), "preprocessing_failures.tsv")
    tested = result.tested
    log_evaluation_plots(ctx, result.labels[tested], result.predicted[tested], list(result.classes))
    return metrics


def log_nested(
    ctx: RunContext, evaluator: NestedEvaluator, data: SpectralSet, title: str, fast: bool
) -> dict[str, float]:
    """Run the nested search over the run's own ``preprocess``/``feature``/``classifier`` nodes and log its
    outer evaluation, the choices per fold, their spread, the inner scores and the non-nested comparison."""
    from sensorbot.spectra.evaluation.nested import SEARCHED

    base = {k: (ctx.node(k) if OmegaConf.select(ctx.cfg, k) is not None else None) for k in SEARCHED}
    outcome = evaluator.evaluate(data, base, fast)
    metrics = log_evaluation(ctx, outcome.result, data, {}, f"nested {title}")
    for name, table in outcome.tables.items():
        ctx.log_text(table.to_csv(sep="\t", index=False), name)
    if outcome.non_nested_best is not None:
        ctx.log_text(outcome.non_nested_best + "\n", "nested/non_nested_best.txt")
    metrics.update(outcome.metrics)
    return metrics


def component_title(ctx: RunContext) -> str:
    """``feature+classifier`` names of the run, for table rows and figure titles."""
    names = []
    for key in ("feature", "classifier"):
        node = ctx.node(key)
        names.append(node.get("name", key) if isinstance(node, Mapping) else str(node))
    return "+".join(names)


def build_pipeline(ctx: RunContext, key: str = "preprocess") -> Pipeline | None:
    """The preprocessing pipeline of the run's config node ``key``, or ``None`` if there is none."""
    if OmegaConf.select(ctx.cfg, key) is None:
        return None
    return Pipeline.from_config(ctx.node(key), where=key, source=ctx.source_of(key))
