"""Model plots (seed §3.5.5, Fig. 3.9): PCA loadings, LDA classification functions, score scatter plots.

The models are fitted on the run's (preprocessed) spectra with the project's own components: PCA is the
``pca`` feature (:class:`~sensorbot.spectra.features.pca.PCAFeatures`), LDA scikit-learn's
``LinearDiscriminantAnalysis`` on the PCA scores, as the seed classifies PC scores (§3.5.4).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from matplotlib.figure import Figure
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

from sensorbot.registry import PLOT
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.features.pca import NComponents, PCAFeatures, Variance
from sensorbot.spectra.plots.base import (
    WAVENUMBER_LABEL,
    Plot,
    PlotInputs,
    PlotSkipped,
    finite_rows,
    legend_outside,
    new_figure,
)


def fit_pca(inputs: PlotInputs, groups: list[str], variance: float, n_components: int | None) -> tuple:
    """PCA of the finite spectra of ``groups``: ``(model, scores, labels)``."""
    data = inputs.spectra
    rows = finite_rows(data) & np.isin(data.labels, groups)
    X, labels = data.intensities[rows], data.labels[rows]
    if X.shape[0] < 2:
        raise PlotSkipped(f"PCA needs at least 2 finite spectra, got {X.shape[0]}")
    k = None if n_components is None else min(n_components, X.shape[0], X.shape[1])
    pca = PCAFeatures(variance=variance, n_components=k).fit(X)
    return pca, pca.transform(X), labels


def fit_lda(inputs: PlotInputs, groups: list[str], variance: float, n_components: int | None) -> tuple:
    """PCA, then LDA on its scores: ``(pca, lda, scores, labels)``; at least two groups."""
    if len(groups) < 2:
        raise PlotSkipped(f"LDA needs at least two groups, got {groups}")
    pca, scores, labels = fit_pca(inputs, groups, variance, n_components)
    lda = LinearDiscriminantAnalysis(solver="svd", store_covariance=True).fit(scores, labels)
    return pca, lda, scores, labels


def classification_functions(lda: LinearDiscriminantAnalysis) -> np.ndarray:
    """Fisher's classification-function coefficients ``Σ⁻¹ μ_k`` per group, ``(n_groups, n_features)``.

    scikit-learn keeps one coefficient row only for two groups (their difference); the seed plots one
    classification function per group, so they are computed from the pooled covariance and group means.
    """
    return np.linalg.lstsq(lda.covariance_, lda.means_.T, rcond=None)[0].T


@PLOT.register("pca_loadings")
@declared
class PCALoadingsPlot(Plot):
    """The loadings (coefficients) of the first ``n_components`` principal components over wavenumber."""

    n_components: Annotated[int, Ge(1), Doc("leading components drawn")] = 3
    groups: list[str] | None = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        groups = inputs.groups(self.groups, self.plot_name)
        pca, _, labels = fit_pca(inputs, groups, 1.0, self.n_components)
        k = pca.n_components_
        figure, axes = new_figure(k, 1, height=1.9 * k + 1.0, sharex=True)
        axes = np.atleast_1d(axes)
        x = inputs.spectra.wavenumbers
        for i, ax in enumerate(axes):
            ax.plot(x, pca.components_[i], color="0.15", lw=1.0)
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.set_ylabel(f"PC{i + 1} loading (1)\n({100 * pca.explained_variance_ratio_[i]:.1f} % var.)")
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel(WAVENUMBER_LABEL)
        axes[0].set_title(self.heading(f"PCA loadings ({labels.size} spectra, {len(groups)} groups)"))
        return figure


@PLOT.register("lda_coefficients")
@declared
class LDACoefficientsPlot(Plot):
    """LDA classification-function coefficients per group, mapped back onto the wavenumber axis.

    LDA is fitted on PCA scores (``variance`` or ``n_components`` as the ``pca`` feature); a group's
    coefficients on the scores times the PCA loadings give its coefficients per wavenumber.
    """

    variance: Variance = 0.95
    n_components: NComponents = None
    groups: list[str] | None = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        groups = inputs.groups(self.groups, self.plot_name)
        pca, lda, _, _ = fit_lda(inputs, groups, self.variance, self.n_components)
        coefficients = classification_functions(lda) @ pca.components_
        figure, ax = new_figure()
        x = inputs.spectra.wavenumbers
        for g, row in zip(lda.classes_, coefficients, strict=True):
            ax.plot(x, row, color=inputs.colors[g], lw=1.1, label=str(g))
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel("Classification-function coefficient (1/a.u.)")
        legend_outside(ax, ncols=2 if len(groups) > 14 else 1)
        ax.grid(alpha=0.3)
        ax.set_title(self.heading(f"LDA classification functions (on {pca.n_components_} PC scores)"))
        return figure


@PLOT.register("score_scatter")
@declared
class ScoreScatterPlot(Plot):
    """PC scores or LDA discriminant-function scores, one chosen component per axis (seed Fig. 3.9).

    ``space``: ``pca`` or ``lda``; ``x``/``y``: 1-based component numbers; with a single discriminant
    function (two groups) the scores are drawn along x with the groups spread on y.
    """

    space: Literal["pca", "lda"] = "pca"
    x: Annotated[int, Ge(1), Doc("1-based component number on the x axis")] = 1
    y: Annotated[int, Ge(1), Doc("1-based component number on the y axis")] = 2
    variance: Variance = 0.95
    n_components: NComponents = None
    groups: list[str] | None = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        groups = inputs.groups(self.groups, self.plot_name)
        if self.space == "pca":
            need = max(self.x, self.y)
            n_components = max(need, self.n_components or 0)
            pca, scores, labels = fit_pca(inputs, groups, 1.0, n_components)
            names = [
                f"PC{i + 1} score (a.u.; {100 * r:.1f} % var.)" for i, r in enumerate(pca.explained_variance_ratio_)
            ]
            what = "Principal component scores"
        else:
            _, lda, pc_scores, labels = fit_lda(inputs, groups, self.variance, self.n_components)
            scores = lda.transform(pc_scores)
            names = [f"Discriminant function {i + 1} score (a.u.)" for i in range(scores.shape[1])]
            what = "Discriminant function scores"
        available = scores.shape[1]
        if self.x > available:
            raise PlotSkipped(f"score_scatter: x={self.x} but only {available} {self.space} components exist")
        figure, ax = new_figure(width=7.5, height=6.0)
        one_d = self.y > available
        for i, g in enumerate(groups):
            sel = labels == g
            xs = scores[sel, self.x - 1]
            if one_d:
                jitter = np.random.default_rng(i).uniform(-0.15, 0.15, xs.size)
                ys = i + jitter
            else:
                ys = scores[sel, self.y - 1]
            ax.scatter(xs, ys, s=22, color=inputs.colors[g], alpha=0.8, edgecolors="none", label=f"{g} (n={sel.sum()})")
        ax.set_xlabel(names[self.x - 1])
        if one_d:
            ax.set_yticks(range(len(groups)), groups)
            ax.set_ylabel(f"Group (only {available} component; spread for legibility)")
        else:
            ax.set_ylabel(names[self.y - 1])
        legend_outside(ax, ncols=2 if len(groups) > 14 else 1)
        ax.grid(alpha=0.3)
        ax.set_title(self.heading(what))
        return figure
