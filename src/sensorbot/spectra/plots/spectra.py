"""Spectrum plots (seed §3.5.5, Fig. 3.8): individual spectra, group means with intervals, mean differences."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from matplotlib.figure import Figure

from sensorbot.registry import PLOT
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.plots.base import (
    INTENSITY_LABEL,
    VALID_START_CM,
    WAVENUMBER_LABEL,
    Plot,
    PlotInputs,
    PlotSkipped,
    finite_rows,
    legend_outside,
    new_figure,
    stack_offsets,
    valid_range,
)

Interval = Literal["sd", "sd196", "sem", "none"]
StartCm = Annotated[float | None, Unit("cm⁻¹"), Doc("the axis shown starts here; null = the whole axis")]
Stack = Annotated[bool, Doc("offset the groups vertically")]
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


@PLOT.register("spectra")
@declared
class SpectraPlot(Plot):
    """A few individual spectra per group, raw and processed, offset per group, with the preprocessing
    background over the raw ones.

    ``groups``: groups to draw (None = all); ``max_per_group``: spectra drawn per group (the first ones;
    for many spectra use ``group_means``); ``show``: ``processed``, ``raw`` or ``both`` (two panels);
    ``background``: overlay the background the preprocessing subtracted (dashed) on the raw panel, when
    the run has one; ``stack``: offset each group vertically; ``start_cm``: the axis shown starts here
    (cm⁻¹; null = the whole axis; default above the laser-line filter's edge).
    """

    groups: list[str] | None = None
    max_per_group: Annotated[int, Ge(1), Doc("spectra drawn per group, the first ones")] = 3
    show: Literal["processed", "raw", "both"] = "both"
    background: Annotated[bool, Doc("overlay the subtracted background on the raw panel")] = True
    stack: Stack = True
    start_cm: StartCm = VALID_START_CM
    title: str | None = None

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
        height = max(4.0, 0.5 * len(groups) + 1.5) if self.stack else 4.0
        figure, axes = new_figure(1, len(panels), width=5.5 * len(panels) + 2.0, height=height)
        axes = np.atleast_1d(axes)
        for ax, panel in zip(axes, panels, strict=True):
            shown = inputs.raw if panel == "raw" else data
            keep = valid_range(shown.wavenumbers, self.start_cm)
            x = shown.wavenumbers[keep]
            curves = [shown.intensities[rows[data.labels[rows] == g]][:, keep] for g in groups]
            offsets = stack_offsets([c.ravel() for c in curves], self.stack)
            background = None
            if panel == "raw" and self.background and "background" in inputs.providers:
                axis, _, background = inputs.need("background", self.plot_name)(rows)
            for g, block, off in zip(groups, curves, offsets, strict=True):
                for j, y in enumerate(block):
                    ax.plot(x, y + off, color=inputs.colors[g], lw=0.9, label=g if j == 0 else None)
            if background is not None:
                bkeep = valid_range(axis, self.start_cm)
                offset_of = dict(zip(groups, offsets, strict=True))
                for k, i in enumerate(rows):
                    g = data.labels[i]
                    ax.plot(axis[bkeep], background[k][bkeep] + offset_of[g], color=inputs.colors[g], lw=1.0, ls="--")
                ax.plot([], [], color="0.3", lw=1.0, ls="--", label="estimated background")
            ax.set_xlabel(WAVENUMBER_LABEL)
            ax.set_ylabel(f"{INTENSITY_LABEL}, {panel}" + (" (groups offset)" if self.stack else ""))
            if self.stack:
                ax.set_yticks([])
            ax.set_title(f"{panel} spectra")
            ax.grid(alpha=0.3)
        legend_outside(axes[-1], ncols=2 if len(groups) > 14 else 1)
        figure.suptitle(self.heading(f"Spectra (first {self.max_per_group} per group)"))
        return figure


@PLOT.register("group_means")
@declared
class GroupMeansPlot(Plot):
    """Group mean spectra with ± SD, ± 1.96 SD (the seed's Fig. 3.8) or ± SEM bands.

    ``interval``: ``sd``, ``sd196``, ``sem`` or ``none``; ``groups``: groups to draw (None = all);
    ``stack``: offset the groups vertically so many groups stay readable; ``start_cm``: the axis shown
    starts here (cm⁻¹; null = the whole axis).
    """

    interval: Interval = "sd196"
    groups: list[str] | None = None
    stack: Stack = True
    start_cm: StartCm = VALID_START_CM
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        data = inputs.spectra
        ok = finite_rows(data)
        groups = inputs.groups(self.groups, self.plot_name)
        keep = valid_range(data.wavenumbers, self.start_cm)
        stats = [mean_and_interval(data.intensities[ok & (data.labels == g)][:, keep], self.interval) for g in groups]
        offsets = stack_offsets([m for m, _ in stats], self.stack)
        figure, ax = new_figure(height=max(5.0, 0.55 * len(groups) + 2.5) if self.stack else 5.0)
        x = data.wavenumbers[keep]
        for g, (mean, half), off in zip(groups, stats, offsets, strict=True):
            n = int(np.sum(ok & (data.labels == g)))
            ax.plot(x, mean + off, color=inputs.colors[g], lw=1.2, label=f"{g} (n={n})")
            if self.interval != "none":
                ax.fill_between(x, mean - half + off, mean + half + off, color=inputs.colors[g], alpha=0.22, lw=0)
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(INTENSITY_LABEL + (" (groups offset)" if self.stack else ""))
        if self.stack:
            ax.set_yticks([])
        legend_outside(ax, ncols=2 if len(groups) > 14 else 1)
        ax.grid(alpha=0.3)
        band = f" {INTERVAL_LABEL[self.interval]}" if self.interval != "none" else ""
        ax.set_title(self.heading(f"Group mean spectra{band}"))
        return figure


@PLOT.register("mean_difference")
@declared
class MeanDifferencePlot(Plot):
    """Differences between group means (seed §3.5.5): every group minus ``reference``.

    ``reference``: the group subtracted (None = the first group in sorted order); ``groups``: groups to
    compare with it (None = all others); ``interval``: shade ± 1.96 standard errors of the difference;
    ``stack``: offset each difference vertically (each has its own dashed zero line); ``start_cm``: the
    axis shown starts here (cm⁻¹; null = the whole axis).
    """

    reference: Annotated[str | None, Doc("the group subtracted; null = the first in sorted order")] = None
    groups: list[str] | None = None
    interval: Annotated[bool, Doc("shade 1.96 standard errors of the difference")] = True
    stack: Stack = True
    start_cm: StartCm = VALID_START_CM
    title: str | None = None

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
        keep = valid_range(data.wavenumbers, self.start_cm)
        ref = data.intensities[ok & (data.labels == reference)][:, keep]
        x = data.wavenumbers[keep]
        blocks = [data.intensities[ok & (data.labels == g)][:, keep] for g in others]
        diffs = [X.mean(axis=0) - ref.mean(axis=0) for X in blocks]
        offsets = stack_offsets(diffs, self.stack)
        figure, ax = new_figure(height=max(5.0, 0.5 * len(others) + 2.5) if self.stack else 5.0)
        for g, X, diff, off in zip(others, blocks, diffs, offsets, strict=True):
            ax.plot(x, diff + off, color=inputs.colors[g], lw=1.2, label=f"{g} − {reference}")
            if self.stack:
                ax.axhline(off, color=inputs.colors[g], lw=0.6, ls=":")
            if self.interval and X.shape[0] > 1 and ref.shape[0] > 1:
                se = np.sqrt(X.var(axis=0, ddof=1) / X.shape[0] + ref.var(axis=0, ddof=1) / ref.shape[0])
                lo, hi = diff - 1.96 * se + off, diff + 1.96 * se + off
                ax.fill_between(x, lo, hi, color=inputs.colors[g], alpha=0.22, lw=0)
        if not self.stack:
            ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(f"Difference of means ({INTENSITY_LABEL})" + (", offset; dotted = 0" if self.stack else ""))
        if self.stack:
            ax.set_yticks([])
        legend_outside(ax, ncols=2 if len(others) > 14 else 1)
        ax.grid(alpha=0.3)
        shade = " (± 1.96 SE shaded)" if self.interval else ""
        ax.set_title(self.heading(f"Difference between group means{shade}"))
        return figure
