"""Interpretation plots: fitted peaks (seed Fig. 3.6), discriminating regions (Fig. 3.7), peak lookup (§3.5.5)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from matplotlib.figure import Figure

from sensorbot.registry import PLOT
from sensorbot.registry.declare import Doc, Unit, declared
from sensorbot.spectra.discriminating_regions import significant_peaks
from sensorbot.spectra.plots.base import (
    INTENSITY_LABEL,
    VALID_START_CM,
    WAVENUMBER_LABEL,
    Plot,
    PlotInputs,
    PlotSkipped,
    legend_outside,
    new_figure,
    place_labels,
)

XLim = Annotated[list[float] | None, Unit("cm⁻¹"), Doc("[low, high] of the axis shown; null = from the filter edge")]
MaxLabels = Annotated[int, Doc("at most this many peaks are labelled")]


def _short(components: str, limit: int = 2) -> str:
    names = [c for c in components.split("; ") if c]
    return ", ".join(names[:limit]) + (" …" if len(names) > limit else "")


def _xlim(ax, xlim: list[float] | None, x: np.ndarray | None = None) -> None:
    """``xlim`` if given; else, for an axis reaching below the laser-line filter's edge, from that edge on."""
    if xlim is not None:
        if len(xlim) != 2 or xlim[0] >= xlim[1]:
            raise PlotSkipped(f"xlim must be [low, high] in cm^-1, got {xlim}")
        ax.set_xlim(*xlim)
    elif x is not None and x[0] < VALID_START_CM < x[-1]:
        ax.set_xlim(VALID_START_CM, float(x[-1]))


def _one_label_per_peak(table: Any, result: Any, merge_cm: float = 4.0) -> list[dict]:
    """Significant peaks to mark, strongest |coefficient| first; a peak found in both group means (centres
    within ``merge_cm``) is marked once, on the higher mean."""
    if len(table) == 0:
        return []
    x = result.wavenumbers
    rows = []
    for row in table.to_dict(orient="records"):
        mean = result.means[list(result.groups).index(row["spectrum"])]
        row["tip"] = float(np.interp(row["centre_cm"], x, mean))
        row["weight"] = float(np.interp(row["centre_cm"], x, np.abs(result.coefficients)))
        rows.append(row)
    rows.sort(key=lambda r: (-r["weight"], -r["tip"]))
    kept: list[dict] = []
    for row in rows:
        if all(abs(row["centre_cm"] - k["centre_cm"]) > merge_cm for k in kept):
            kept.append(row)
    return kept


@PLOT.register("fitted_peaks")
@declared
class FittedPeaksPlot(Plot):
    """A spectrum with its fitted Gaussian–Lorentzian peaks (black), initial centres (red asterisks) and
    region ends (green circles), as the seed's Fig. 3.6.

    ``group``: which characterized spectrum (a group mean; None = the first); ``xlim``: ``[low, high]`` cm⁻¹.
    """

    group: Annotated[str | None, Doc("the characterized spectrum drawn; null = the first")] = None
    xlim: XLim = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        result = inputs.need("peaks", self.plot_name)
        if not result.spectra:
            raise PlotSkipped("plot 'fitted_peaks': no spectra were characterized")
        try:
            spectrum = result.get(self.group) if self.group is not None else result.spectra[0]
        except KeyError as exc:
            raise PlotSkipped(f"plot 'fitted_peaks': {exc.args[0]}") from None
        figure, ax = new_figure(width=10.0, height=5.0)
        colour = inputs.colors[spectrum.name]
        x, y = spectrum.wavenumbers, spectrum.intensities
        ax.plot(x, y, color=colour, lw=1.0, label=f"{spectrum.name} (data)")
        peaks = (
            spectrum.peaks[spectrum.peaks["method"] == spectrum.peaks["method"].iloc[0]]
            if len(spectrum.peaks)
            else spectrum.peaks
        )
        for k, (_, row) in enumerate(peaks.iterrows()):
            if np.isfinite(row["r2"]):
                xs, curve = spectrum.model_curve(row)
                ax.plot(xs, curve, color="black", lw=1.1, label="Gaussian–Lorentzian fit (Eq. 3.1)" if k == 0 else None)
        if len(peaks):
            tips = np.interp(peaks["candidate_cm"], x, y)
            ax.plot(peaks["candidate_cm"], tips, "*", color="red", ms=9, ls="none", label="initial peak centre")
            ends = np.r_[peaks["region_start_cm"], peaks["region_end_cm"]]
            ax.plot(ends, np.interp(ends, x, y), "o", mfc="none", mec="green", ms=6, ls="none", label="region end")
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(INTENSITY_LABEL)
        _xlim(ax, self.xlim, x)
        ax.set_ylim(top=1.08 * float(np.max(y[x >= ax.get_xlim()[0]])))
        ax.grid(alpha=0.3)
        legend_outside(ax)
        method = peaks["method"].iloc[0].replace("_", " ") if len(peaks) else "-"
        median = float(np.nanmedian(peaks["r2"])) if len(peaks) else float("nan")
        ax.set_title(
            self.heading(
                f"Peak characterization of {spectrum.name}: {len(peaks)} peaks, {method}, median R² {median:.3f}"
            )
        )
        return figure


@PLOT.register("discriminating_regions")
@declared
class DiscriminatingRegionsPlot(Plot):
    """Both group means with the discriminating regions shaded (yellow) and the significant peaks marked and
    named from the band table (asterisks), as the seed's Fig. 3.7; below, the PLS coefficients and threshold.

    ``max_labels``: at most this many peaks are named (the strongest |coefficient| first); ``xlim``: cm⁻¹.
    """

    max_labels: MaxLabels = 12
    xlim: XLim = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        result = inputs.need("regions", self.plot_name)
        if "significant_peaks" in inputs.providers:
            table = inputs.need("significant_peaks", self.plot_name)
        else:
            analysis = inputs.need("peak_analysis", self.plot_name)
            bands = inputs.need("bands", self.plot_name) if "bands" in inputs.providers else None
            table, _ = significant_peaks(result, analysis, bands)
        figure, (top, bottom) = new_figure(2, 1, width=10.0, height=7.0, sharex=True, height_ratios=[3, 1.3])
        x = result.wavenumbers
        for row in result.regions.itertuples():
            for ax in (top, bottom):
                ax.axvspan(row.start_cm - 0.5, row.end_cm + 0.5, color="gold", alpha=0.35, lw=0)
        for name, mean, n in zip(result.groups, result.means, result.counts, strict=True):
            top.plot(x, mean, color=inputs.colors[name], lw=1.1, label=f"{name} mean (n={n})")
        marked = _one_label_per_peak(table, result)
        texts = []
        for row in marked[: self.max_labels]:
            top.plot(row["centre_cm"], row["tip"], "*", color="black", ms=9)
            name = _short(row.get("components", "") or "")
            label = f"{row['centre_cm']:.0f}" + (f"\n{name}" if name else "")
            texts.append(top.text(row["centre_cm"], row["tip"], label, ha="center", va="bottom", fontsize="x-small"))
        top.plot([], [], "*", color="black", ms=9, ls="none", label="peak in a region")
        top.fill_between([], [], color="gold", alpha=0.35, label="discriminating region")
        top.set_ylabel(INTENSITY_LABEL)
        top.set_ylim(top=float(np.max(result.means)) * 1.35)
        legend_outside(top)
        top.grid(alpha=0.3)
        bottom.plot(x, result.coefficients, color="0.2", lw=0.9)
        for sign in (1, -1):
            bottom.axhline(sign * result.threshold, color="darkorange", lw=0.8, ls="--")
        bottom.set_ylabel("PLS coefficient (1/a.u.)")
        bottom.set_xlabel(WAVENUMBER_LABEL)
        bottom.grid(alpha=0.3)
        _xlim(bottom, self.xlim, x)
        shown = x >= bottom.get_xlim()[0]
        place_labels(
            top, texts, avoid=(np.tile(x[shown], len(result.means)), np.concatenate([m[shown] for m in result.means]))
        )
        a, b = result.groups
        top.set_title(
            self.heading(
                f"Discriminating regions, {a} (0) vs {b} (1): {len(result.regions)} regions, {len(marked)} peaks"
            )
        )
        return figure


@PLOT.register("peak_lookup")
@declared
class PeakLookupPlot(Plot):
    """A spectrum with positions annotated by the band table (seed §3.5.5 "peak lookup").

    ``group``: the group mean to draw (None = the first group); ``positions``: cm⁻¹ to look up (None = the
    fitted peak centres of that group, strongest first); ``max_labels``: at most this many annotations.
    """

    group: Annotated[str | None, Doc("the group mean drawn; null = the first group")] = None
    positions: Annotated[list[float] | None, Unit("cm⁻¹"), Doc("looked up; null = the fitted peak centres")] = None
    max_labels: MaxLabels = 12
    xlim: XLim = None
    title: str | None = None

    def render(self, inputs: PlotInputs) -> Figure:
        lookup = inputs.need("bands", self.plot_name)
        data = inputs.spectra
        group = self.group if self.group is not None else data.classes[0]
        rows = (data.labels == group) & np.isfinite(data.intensities).all(axis=1)
        if not rows.any():
            raise PlotSkipped(f"plot 'peak_lookup': no finite spectra of group {group!r}")
        x, y = data.wavenumbers, data.intensities[rows].mean(axis=0)
        if self.positions is not None:
            positions = np.asarray(self.positions, dtype=float)
        else:
            peaks = inputs.need("peaks", self.plot_name).get(group).peaks
            peaks = peaks.sort_values("amplitude", ascending=False)
            positions = peaks["centre_cm"].to_numpy(float)
        positions = positions[(positions >= x[0]) & (positions <= x[-1])][: self.max_labels]
        table = lookup.table()
        figure, ax = new_figure(width=10.0, height=5.5)
        ax.plot(x, y, color=inputs.colors[group], lw=1.0, label=f"{group} mean")
        texts = []
        for position in np.sort(positions):
            names = table.components_near(position, lookup.tolerance_cm)
            tip = float(np.interp(position, x, y))
            ax.plot(position, tip, "v", color="0.3", ms=4)
            text = f"{position:.0f}: " + (_short("; ".join(names)) if names else "no band in table")
            texts.append(ax.text(position, tip, text, ha="center", va="bottom", fontsize="x-small"))
        ax.plot([], [], "v", color="0.3", ms=4, ls="none", label="looked-up position")
        ax.set_xlabel(WAVENUMBER_LABEL)
        ax.set_ylabel(INTENSITY_LABEL)
        _xlim(ax, self.xlim, x)
        top = float(np.max(y[x >= ax.get_xlim()[0]]))
        ax.set_ylim(top=top * 1.35 if top > 0 else None)
        ax.grid(alpha=0.3)
        legend_outside(ax)
        shown = x >= ax.get_xlim()[0]
        place_labels(ax, texts, avoid=(x[shown], y[shown]))
        ax.set_title(self.heading(f"Peak lookup in the band table (± {lookup.tolerance_cm:g} cm$^{{-1}}$): {group}"))
        return figure
