"""Evaluation plots (seed §3.5.4, Fig. 3.5): pie charts of the predicted groups per true group, confusion matrix.

:func:`evaluation_figures` draws the standard plots of an evaluation; an experiment logs them with
:func:`sensorbot.experiments.reporting.log_evaluation_plots`::

    figures = evaluation_figures(truth, predicted)   # e.g. cv.labels[cv.tested], cv.predicted[cv.tested]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from sklearn.metrics import ConfusionMatrixDisplay, confusion_matrix

from sensorbot.registry import PLOT
from sensorbot.registry.declare import declared
from sensorbot.spectra.plots.base import GroupColors, Plot, PlotInputs, PlotSkipped, new_figure


def _classes(truth: np.ndarray, predicted: np.ndarray, classes: Sequence[str] | None) -> list[str]:
    return [str(c) for c in classes] if classes is not None else sorted(set(truth.tolist()) | set(predicted.tolist()))


def _check(truth: Any, predicted: Any) -> tuple[np.ndarray, np.ndarray]:
    truth, predicted = np.asarray(truth).astype(str), np.asarray(predicted).astype(str)
    if truth.shape != predicted.shape or truth.ndim != 1:
        raise ValueError(f"truth and predicted must be 1-D of one length, got {truth.shape} and {predicted.shape}")
    if truth.size == 0:
        raise PlotSkipped("the evaluation has no tested spectra")
    return truth, predicted


def draw_confusion_matrix(
    truth: Any,
    predicted: Any,
    classes: Sequence[str] | None = None,
    normalize: Literal["none", "true"] = "none",
    title: str | None = None,
) -> Figure:
    """Confusion matrix: rows true groups, columns predicted groups (counts or row fractions)."""
    truth, predicted = _check(truth, predicted)
    labels = _classes(truth, predicted, classes)
    size = max(4.5, 0.55 * len(labels) + 2.5)
    figure, ax = new_figure(width=size + 1.2, height=size)
    matrix = confusion_matrix(truth, predicted, labels=labels, normalize=None if normalize == "none" else "true")
    display = ConfusionMatrixDisplay(matrix, display_labels=labels)
    display.plot(ax=ax, cmap="Blues", colorbar=True, values_format="d" if normalize == "none" else ".2f")
    ax.set_xlabel("Predicted group")
    ax.set_ylabel("True group")
    ax.tick_params(axis="x", labelrotation=45 if len(labels) > 5 else 0)
    accuracy = float(np.mean(truth == predicted))
    ax.set_title(title or f"Confusion matrix (n={truth.size}, accuracy {100 * accuracy:.1f} %)")
    return figure


def draw_pie_charts(
    truth: Any,
    predicted: Any,
    colors: GroupColors | None = None,
    classes: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """One pie per true group: the share of its spectra assigned to each group (seed Fig. 3.5)."""
    truth, predicted = _check(truth, predicted)
    labels = _classes(truth, predicted, classes)
    colors = colors or GroupColors(labels)
    groups = [g for g in labels if np.any(truth == g)]
    cols = min(4, len(groups))
    rows = math.ceil(len(groups) / cols)
    figure, axes = new_figure(rows, cols, width=3.3 * cols + 1.8, height=3.2 * rows + 0.6)
    axes = np.atleast_1d(axes).ravel()
    for ax, g in zip(axes, groups, strict=False):
        got = predicted[truth == g]
        names = [c for c in labels if np.any(got == c)]
        counts = [int(np.sum(got == c)) for c in names]
        ax.pie(
            counts,
            colors=[colors[c] for c in names],
            autopct=lambda pct: f"{pct:.0f} %" if pct >= 5 else "",
            startangle=90,
            counterclock=False,
            wedgeprops={"edgecolor": "white", "linewidth": 1},
            textprops={"fontsize": "small"},
        )
        correct = 100.0 * float(np.mean(got == g))
        ax.set_title(f"{g} (n={got.size})\n{correct:.0f} % correct", fontsize="medium")
    for ax in axes[len(groups) :]:
        ax.set_axis_off()
    handles = [Patch(facecolor=colors[c], label=c) for c in labels if np.any(predicted == c)]
    figure.legend(handles=handles, title="Assigned group", loc="outside right center", fontsize="small")
    figure.suptitle(title or f"Classification results per true group (n={truth.size})")
    return figure


def evaluation_figures(
    truth: Any,
    predicted: Any,
    classes: Sequence[str] | None = None,
    colors: GroupColors | None = None,
    prefix: str = "evaluation",
) -> dict[str, Figure]:
    """The standard plots of an evaluation by file stem: ``<prefix>_confusion_matrix`` and ``<prefix>_pie_charts``.

    ``truth``/``predicted``: one label per tested spectrum; ``classes``: label order (None = sorted union);
    ``colors``: the run's group colours (None = a fresh mapping of the labels). With no tested spectra
    there is nothing to draw and the mapping is empty.
    """
    try:
        return {
            f"{prefix}_confusion_matrix": draw_confusion_matrix(truth, predicted, classes),
            f"{prefix}_pie_charts": draw_pie_charts(truth, predicted, colors, classes),
        }
    except PlotSkipped:
        return {}


@PLOT.register("confusion_matrix")
@declared
class ConfusionMatrixPlot(Plot):
    """Confusion matrix of the run's evaluation; ``normalize``: ``none`` (counts) or ``true`` (row fractions)."""

    normalize: Literal["none", "true"] = "none"
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        truth, predicted = inputs.need("evaluation", self.plot_name)
        return draw_confusion_matrix(truth, predicted, normalize=self.normalize, title=self.title)


@PLOT.register("pie_charts")
@declared
class PieChartsPlot(Plot):
    """Pie charts of the run's evaluation, one per true group (seed Fig. 3.5)."""

    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        truth, predicted = inputs.need("evaluation", self.plot_name)
        return draw_pie_charts(truth, predicted, inputs.colors, title=self.title)
