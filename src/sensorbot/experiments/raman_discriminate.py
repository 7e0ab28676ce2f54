"""``raman_discriminate``: where two groups of spectra differ and which peaks and components lie there.

Seed §3.5.4.3 (Fig. 3.7): PLS regression of a 0/1 group response on the intensities gives coefficients;
those above the threshold mark the discriminating regions (``discriminate`` node). The peaks of both
group means (``peaks`` node, §3.5.4.2) inside a region are the most significant peaks, and the band table
(``bands`` node) names the components that may cause them. Artifacts: ``regions.tsv``,
``significant_peaks.tsv``, ``coefficients.tsv``, ``notes.txt`` and the figures of the ``plot`` node (drawn
from the spectra of the two groups, labelled with the group names).
"""

from __future__ import annotations

import logging
from typing import Annotated

import numpy as np
import pandas as pd

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.raman_plots import RamanPlots, build_plots, prepare_inputs, render_plots
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, Ge, Unit, declared
from sensorbot.spectra.discriminating_regions import significant_peaks, two_groups
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.plots.base import GroupColors

log = logging.getLogger(__name__)


@EXPERIMENT.register("raman_discriminate")
@declared
class RamanDiscriminate(RamanPlots):
    """Discriminating regions and significant peaks of two groups (``discriminate.groups``).

    Selection parameters as :class:`~sensorbot.experiments.raman_plots.RamanPlots`;
    ``region_tolerance_cm``: a peak whose centre is this close to a region counts as inside it (cm⁻¹).
    """

    region_tolerance_cm: Annotated[float, Ge(0), Unit("cm⁻¹"), Doc("a peak this close to a region is inside it")] = 0.0

    def run(self, ctx: RunContext) -> dict[str, float]:
        plots = build_plots(ctx)
        data = self.selected(ctx.build("dataset").load())
        analysis = ctx.build("analysis", key="discriminate")
        inputs, failures = prepare_inputs(ctx, data, self.colors)
        processed = inputs.spectra
        result = analysis.analyse(processed)
        peaks = ctx.build("analysis", key="peaks")
        bands = ctx.build("analysis", key="bands")
        table, characterized = significant_peaks(result, peaks, bands, self.region_tolerance_cm)
        for note in result.notes + characterized.notes:
            log.warning("discriminate: %s", note)

        # The figures show the two compared groups under their group names (e.g. normal / abnormal).
        names, _, response = two_groups(processed, analysis.groups)
        used = response >= 0
        inputs.spectra = SpectralSet(
            processed.wavenumbers,
            processed.intensities[used],
            np.asarray(names)[response[used]],
            processed.metadata.iloc[np.flatnonzero(used)],
        )
        if inputs.raw is not None:
            inputs.raw = inputs.raw.subset(used)
            inputs.raw.labels = inputs.spectra.labels.copy()
        inputs.colors = GroupColors(names, self.colors)
        inputs.providers.update(
            regions=lambda: result,
            peak_analysis=lambda: peaks,
            peaks=lambda: characterized,
            bands=lambda: bands,
            significant_peaks=lambda: table,
        )
        inputs.providers.pop("evaluation", None)

        ctx.log_text(result.regions.to_csv(sep="\t", index=False), "regions.tsv")
        ctx.log_text(table.to_csv(sep="\t", index=False), "significant_peaks.tsv")
        coefficients = pd.DataFrame(
            {"wavenumber_cm": result.wavenumbers, "coefficient": result.coefficients, "in_region": result.mask}
        )
        ctx.log_text(coefficients.to_csv(sep="\t", index=False), "coefficients.tsv")
        notes = result.notes + characterized.notes
        ctx.log_text("\n".join(notes) + "\n" if notes else "no problems\n", "notes.txt")
        manifest = render_plots(ctx, inputs, plots)
        a, b = result.groups
        log.info(
            "discriminate %s (%d) vs %s (%d): %d regions, %d significant peaks",
            a,
            result.counts[0],
            b,
            result.counts[1],
            len(result.regions),
            len(table),
        )
        return {
            "n_regions": float(len(result.regions)),
            "discriminating_width_cm": float(result.regions["width_cm"].sum()) if len(result.regions) else 0.0,
            "n_significant_peaks": float(len(table)),
            "max_abs_coefficient": float(np.max(np.abs(result.coefficients))),
            "threshold": float(result.threshold),
            "n_spectra_group_a": float(result.counts[0]),
            "n_spectra_group_b": float(result.counts[1]),
            "n_preprocessing_failures": float(len(failures)),
            "n_figures": float(len(manifest["figures"])),
            "n_figures_skipped": float(len(manifest["skipped"])),
        }
