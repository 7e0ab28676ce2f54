"""``raman_peaks``: peak characterization of every group mean (seed §3.5.4.2, Fig. 3.6) with band assignments.

Artifacts: ``peaks.tsv`` (centre, amplitude, HWHM and FWHM in cm⁻¹, Gaussian ratio, R², region, convergence,
components from the band table), ``candidates.tsv`` (every recorded window maximum and why it was kept or
dropped), ``notes.txt`` (no peaks, colliding regions, fits that did not converge), one ``fitted_peaks_<group>``
figure per characterized spectrum and the figures of the ``plot`` node.
"""

from __future__ import annotations

import logging
from typing import Annotated

import numpy as np
import pandas as pd

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.raman_plots import RamanPlots, build_plots, prepare_inputs, render_plots, safe_stem
from sensorbot.experiments.reporting import save_figure
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.plots.interpretation import FittedPeaksPlot

log = logging.getLogger(__name__)


@EXPERIMENT.register("raman_peaks")
@declared
class RamanPeaks(RamanPlots):
    """Characterize the peaks of the selected spectra (``peaks`` node) and assign bands (``bands`` node).

    Selection parameters as :class:`~sensorbot.experiments.raman_plots.RamanPlots`; ``max_figures``: at most
    this many fitted-peak figures.
    """

    max_figures: Annotated[int, Ge(0), Doc("fitted-peak figures drawn at most")] = 12

    def run(self, ctx: RunContext) -> dict[str, float]:
        plots = build_plots(ctx)
        data = self.selected(ctx.build("dataset").load())
        analysis = ctx.build("analysis", key="peaks")
        bands = ctx.build("analysis", key="bands")
        inputs, failures = prepare_inputs(ctx, data, self.colors)
        result = analysis.analyse(inputs.spectra)
        inputs.providers.update(peaks=lambda: result, peak_analysis=lambda: analysis, bands=lambda: bands)
        table = bands.table().annotate(result.table(), bands.tolerance_cm)
        candidates = [s.candidates.assign(spectrum=s.name) for s in result.spectra if not s.candidates.empty]
        ctx.log_text(table.to_csv(sep="\t", index=False), "peaks.tsv")
        ctx.log_text(pd.concat(candidates).to_csv(sep="\t", index=False) if candidates else "", "candidates.tsv")
        notes = result.notes + [f"band table: {p}" for p in bands.table().problems]
        for note in notes:
            log.warning("peaks: %s", note)
        ctx.log_text("\n".join(notes) + "\n" if notes else "no problems\n", "notes.txt")
        for spectrum in result.spectra[: self.max_figures]:
            figure = FittedPeaksPlot(group=spectrum.name).render(inputs)
            save_figure(ctx, figure, f"fitted_peaks_{safe_stem(spectrum.name)}")
        manifest = render_plots(ctx, inputs, plots)
        metrics = {
            "n_spectra_characterized": float(len(result.spectra)),
            "n_peaks": float(len(table)),
            "median_r2": float(np.nanmedian(table["r2"])) if len(table) else float("nan"),
            "min_r2": float(np.nanmin(table["r2"])) if len(table) else float("nan"),
            "n_fits_not_converged": float((~table["converged"].astype(bool)).sum()) if len(table) else 0.0,
            "n_peaks_overlapping": float(table["note"].str.contains("overlaps").sum()) if len(table) else 0.0,
            "n_peaks_assigned": float((table["components"] != "").sum()) if len(table) else 0.0,
            "n_preprocessing_failures": float(len(failures)),
            "n_figures": float(len(manifest["figures"]) + min(len(result.spectra), self.max_figures)),
        }
        if analysis.method == "both" and len(table):
            metrics.update(method_agreement(table))
        return metrics


def method_agreement(table: pd.DataFrame) -> dict[str, float]:
    """Largest Nelder–Mead vs least-squares differences over the peaks fitted by both (centre, width, ratio)."""
    key = ["spectrum", "candidate_cm"]
    nm = table[table["method"] == "nelder_mead"].set_index(key)
    ls = table[table["method"] == "least_squares"].set_index(key)
    both = nm.merge(ls, left_index=True, right_index=True, suffixes=("_nm", "_ls"))
    return {
        "max_centre_difference_cm": float(np.max(np.abs(both["centre_cm_nm"] - both["centre_cm_ls"]))),
        "max_width_difference_cm": float(np.max(np.abs(both["width_cm_nm"] - both["width_cm_ls"]))),
        "max_ratio_difference": float(np.max(np.abs(both["gaussian_ratio_nm"] - both["gaussian_ratio_ls"]))),
    }
