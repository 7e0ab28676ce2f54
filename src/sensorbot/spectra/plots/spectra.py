"""Spectrum plots (seed §3.5.5, Fig. 3.8): individual spectra, group means with intervals, mean differences."""

from __future__ import annotations

from typing import Literal

import numpy as np
from matplotlib.figure import Figure

from sensorbot.registry import PLOT
from sensorbot.spectra.plots.base import (
    INTENSITY_LABEL,
    WAVENUMBER_LABEL,
    Plot,
    PlotInputs,
    PlotSkipped,
    finite_rows,
    new_figure,
)

Interval = Literal["sd", "sd196", "sem", "none"]
INTERVAL_FACTOR = {"sd": 1.0, "sd196": 1.96, "sem": 1.0, "none": 0.0}
INTERVAL_LABEL = {"sd": "± 1 SD", "sd196": "± 1.96 SD", "sem": "± SEM", "none": ""}


def mean_and_interval(X: np.ndarray, interval: Interval) -> tuple[np.ndarray, np.ndarray]:
    """Point-wise mean and half-width of the interval (SD, 1.96 SD or standard error of the mean)."""
    mean = X.mean(axis=0)
    if interval == "none" or X.shape[0] < 2:
        return mean, np.zeros_like(mean)
    sd = X.std(axis=0, ddof=1)
    if interval == "sem":
        return mean, sd / np.sqrt(X.shape[0])
    return mean, INTERVAL_FACTOR[interval] * sd


def _stack_offsets(curves: list[np.ndarray], stack: bool) -> list[float]:
    """Vertical offsets that separate curves (1.1 × the largest range) when ``stack``; zeros otherwise."""
    if not stack or not curves:
        return [0.0] * len(curves)
    step = 1.1 * max(float(np.nanmax(c) - np.nanmin(c)) for c in curves)
    return [-i * step for i in range(len(curves))]


@PLOT.register("spectra")
class SpectraPlot(Plot):
    """Individual spectra, raw and processed, with the preprocessing background over the raw ones.

    ``groups``: groups to draw (None = all); ``max_per_group``: spectra drawn per group (the first ones);
    ``show``: ``processed``, ``raw`` or ``both`` (two panels); ``background``: overlay the background the
    preprocessing subtracted (dashed) on the raw panel, when the run has one.
    """

    def __init__(
        self,
        groups: list[str] | None = None,
        max_per_group: int = 3,
        show: Literal["processed", "raw", "both"] = "both",
        background: bool = True,
        title: str | None = None,
    ) -> None:
        if max_per_group < 1:
            raise ValueError(f"spectra: max_per_group must be ≥ 1, got {max_per_group}")
        self.groups = groups
        self.max_per_group = max_per_group
        self.show = show
        self.background = background
        self.title = title

    def render(self, inputs: PlotInputs) -> Figure:
        data = inputs.spectra
        groups = inputs.groups(self.groups, self.plot_name)
        rows = np.concatenate([np.flatnonzero(data.labels == g)[: self.max_per_group] for g in groups])
        panels = []
        if self.show in ("raw", "both"):
            if inputs.raw is None:
                if self.show == "raw":
                    raise PlotSkipped("plot 'spectra': show=raw, but this run has no raw spectra")
            else:
                panels.append("raw")
        if self.show in ("processed", "both"):
            panels.append("processed")
        figure, axes = new_figure(len(panels), 1, height=3.2 * len(panels) + 0.8, sharex=False)
        axes = np.atleast_1d(axes)
        for ax, panel in zip(axes, panels, strict=True):
            shown = inputs.raw if panel == "raw" else data
            for g in groups:
                for j, i in enumerate(rows[data.labels[rows] == g]):
                    ax.plot(
                        shown.wavenumbers,
                        shown.intensities[i],
                        color=inputs.colors[g],
                        lw=0.9,
                        label=g if j == 0 else None,
                    )
            if panel == "raw" and self.background and "background" in inputs.providers:
                axis, _, background = inputs.need("background", self.plot_name)(rows)
                if background is not None:
                    for k, i in enumerate(rows):
                        ax.plot(
                            axis,
                            background[k],
                            color=inputs.colors[data.labels[i]],
                            lw=1.0,
                            ls="--",
                            alpha=0.9,
                        )
                    ax.plot([], [], color="0.3", lw=1.0, ls="--", label="estimated background")
            ax.set_xlabel(WAVENUMBER_LABEL)
            ax.set_ylabel(f"{INTENSITY_LABEL}, {panel}")
            ax.legend(fontsize="small", ncols=2 if len(groups) > 6 else 1, loc="upper right")
            ax.grid(alpha=0.3)
        axes[0].set_title(self.heading(f"Spectra (first {self.max_per_group} per group)"))
        return figure


@PLOT.register("group_means")
class GroupMeansPlot(Plot):
    """Group mean spectra with ± SD, ± 1.96 SD (the seed's Fig. 3.8) or ± SEM bands.

    ``interval``: ``sd``, ``sd196``, ``sem`` or ``none``; ``groups``: groups to draw (None = all);
    ``stack``: offset the groups vertically so many groups stay readable.
    """

    def __init__(
        self,
        interval: Interval = "sd196",
        groups: list[str] | None = None,
        stack: bool = False,
        title: str | None = None,
    ) -> None:
        self.interval = interval
        self.groups = groups
        self.stack = stack
        self.title = title

    def render(self, inputs: PlotInputs) -> Figure:
        data = inputs.spectra
        ok = finite_rows(data)
        groups = inputs.groups(self.groups, self.plot_name)
        stats = [mean_and_interval(data.intensities[ok & (data.labels == g)], self.interval) for g in groups]
        offsets = _stack_offsets([m for m, _ in stats], self.stack)
        figure, ax = new_figure(height=max(5.0, 0.55 * len(groups) + 2.5) if self.stack else 5.0)
        x = data.wavenumbers
        for g, (mean, half), off in zip(groups, stats, offsets, strict=True):
            n = int(np.sum(ok & (data.labels == g)))
            ax.plot(x, mean + off, color=inputs.colors[g], lw=1.2, label=f"{g} (n={n})")
            if self.interval != "none":
                ax.fill_between(x, mean - half + off, mean + half + off, color=inputs.colors[g], alpha=0.22, lw=0)
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(INTENSITY_LABEL + (" (groups offset)" if self.stack else ""))
        ax.legend(fontsize="small", ncols=2 if len(groups) > 8 else 1)
        ax.grid(alpha=0.3)
        band = f" {INTERVAL_LABEL[self.interval]}" if self.interval != "none" else ""
        ax.set_title(self.heading(f"Group mean spectra{band}"))
        return figure


@PLOT.register("mean_difference")
class MeanDifferencePlot(Plot):
    """Differences between group means (seed §3.5.5): every group minus ``reference``.

    ``reference``: the group subtracted (None = the first group in sorted order); ``groups``: groups to
    compare with it (None = all others); ``interval``: shade ± 1.96 standard errors of the difference.
    """

    def __init__(
        self,
        reference: str | None = None,
        groups: list[str] | None = None,
        interval: bool = True,
        title: str | None = None,
    ) -> None:
        self.reference = reference
        self.groups = groups
        self.interval = interval
        self.title = title

    def render(self, inputs: PlotInputs) -> Figure:
        data = inputs.spectra
        ok = finite_rows(data)
        present = data.classes
        if len(present) < 2:
            raise PlotSkipped(f"plot 'mean_difference' needs two groups, the data have {present}")
        reference = self.reference if self.reference is not None else present[0]
        if reference not in present:
            raise PlotSkipped(f"plot 'mean_difference': reference {reference!r} is not a group ({', '.join(present)})")
        others = [g for g in inputs.groups(self.groups, self.plot_name) if g != reference]
        ref = data.intensities[ok & (data.labels == reference)]
        figure, ax = new_figure()
        x = data.wavenumbers
        for g in others:
            X = data.intensities[ok & (data.labels == g)]
            diff = X.mean(axis=0) - ref.mean(axis=0)
            ax.plot(x, diff, color=inputs.colors[g], lw=1.2, label=f"{g} − {reference}")
            if self.interval and X.shape[0] > 1 and ref.shape[0] > 1:
                se = np.sqrt(X.var(axis=0, ddof=1) / X.shape[0] + ref.var(axis=0, ddof=1) / ref.shape[0])
                ax.fill_between(x, diff - 1.96 * se, diff + 1.96 * se, color=inputs.colors[g], alpha=0.22, lw=0)
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(f"Difference of means ({INTENSITY_LABEL})")
        ax.legend(fontsize="small", ncols=2 if len(others) > 8 else 1)
        ax.grid(alpha=0.3)
        shade = " (± 1.96 SE shaded)" if self.interval else ""
        ax.set_title(self.heading(f"Difference between group means{shade}"))
        return figure
