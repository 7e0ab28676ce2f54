"""``instrument_calibration``: calibrate every instrument of a dataset from its standards, log a report per instrument.

The dataset must give its raw spectra one by one (``load_spectra``, e.g. ``ramanchada2``). Grouping, the
choice of standards by metadata and all fit parameters come from the task config (see
:mod:`sensorbot.spectra.instrument.instruments`, ``.wavenumber_calibration`` and ``.intensity_calibration``).
Logged: ``instrument_calibration/report.tsv`` (one row per group: Neon file, lines used, RMS residual,
silicon offset, SRM, problems), per group ``<group>.lines.tsv`` (matched Neon lines: measured, reference
wavelength and shift, calibrated, residual), the calibrations as JSON (``calibrations/``; also written to
``store`` when set, for the datasets' ``calibrated`` option), and figures of the fitted correction with the
matched lines and their residuals, and of the intensity correction curves.
"""

from __future__ import annotations

import logging
from dataclasses import field
from typing import Annotated, Any, ClassVar

import numpy as np
import pandas as pd

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.instrument.instruments import GroupCalibration, calibrate_groups, store
from sensorbot.spectra.instrument.intensity_calibration import IntensitySettings
from sensorbot.spectra.instrument.wavenumber_calibration import SILICON_SHIFT, WavenumberSettings
from sensorbot.spectra.readers.base import resolve_path

log = logging.getLogger(__name__)


@EXPERIMENT.register("instrument_calibration")
@declared
class InstrumentCalibration(Experiment):
    """Wavenumber (Neon + silicon) and intensity (NIST SRM) calibration of every instrument group."""

    nodes: ClassVar[dict[str, str]] = {"dataset": "dataset"}

    group_by: list[str] = field(default_factory=lambda: ["instrument", "OP"])
    neon: dict[str, Any] | None = None
    silicon: dict[str, Any] | None = None
    srm: dict[str, Any] | None = None
    wavenumber: WavenumberSettings | None = None
    intensity: IntensitySettings | None = None
    share_wavenumber: Annotated[
        bool, Doc("a group without Neon takes another optical path's of the same instrument")
    ] = True
    zero_by: Annotated[
        list[str] | None,
        Doc("metadata keys naming one laser: its optical paths share one silicon zero (null: each its own)"),
    ] = None
    store: str | None = None

    def run(self, ctx: RunContext) -> dict[str, float]:
        dataset = ctx.build("dataset")
        if not hasattr(dataset, "load_spectra"):
            raise ConfigError(f"dataset: {ctx.node('dataset')} has no per-file spectra (load_spectra) to calibrate")
        spectra = dataset.load_spectra()
        groups = calibrate_groups(
            spectra,
            self.group_by,
            self.neon,
            self.silicon,
            self.srm,
            self.wavenumber or WavenumberSettings(),
            self.intensity or IntensitySettings(),
            self.share_wavenumber,
            self.zero_by,
        )
        if not groups:
            raise ConfigError("task: no group of the dataset has a calibration standard matching neon/silicon/srm")
        report = pd.DataFrame([g.report() for g in groups.values()])
        ctx.log_text(report.to_csv(sep="\t", index=False), "instrument_calibration/report.tsv")
        for name, g in groups.items():
            if g.wavenumber is not None and g.wavenumber_from == name:
                lines = pd.DataFrame(g.wavenumber.lines)
                ctx.log_text(lines.to_csv(sep="\t", index=False), f"instrument_calibration/{name}.lines.tsv")
        for path in store(groups, ctx.artifact_path("calibrations/x").parent):
            ctx.log_artifact(path, "calibrations")
        if self.store:
            store(groups, resolve_path(self.store, "task.store", must_exist=False))
        self._figures(ctx, groups)
        for _, row in report.iterrows():
            log.info(
                "%s: %s, %d Neon lines, RMS %.3f cm^-1, silicon offset %+.2f cm^-1, SRM %s%s",
                row["group"],
                row["neon_file"] or "no Neon",
                row["n_lines_used"],
                row["neon_rms_residual_cm1"],
                row["silicon_offset_cm1"],
                row["srm"] or "-",
                f" ({row['notes']})" if row["notes"] else "",
            )
        own = report[report["wavenumber_from"] == report["group"]]
        metrics = {
            "n_groups": float(len(report)),
            "n_wavenumber_calibrated": float((report["wavenumber_from"] != "").sum()),
            "n_intensity_calibrated": float((report["srm"] != "").sum()),
            "n_problems": float(sum(len(g.notes) for g in groups.values())),
            "max_neon_rms_residual_cm1": float(own["neon_rms_residual_cm1"].max()) if len(own) else float("nan"),
        }
        for _, row in own.iterrows():
            metrics[f"neon_rms_residual_cm1.{row['group']}"] = float(row["neon_rms_residual_cm1"])
            metrics[f"silicon_offset_cm1.{row['group']}"] = float(row["silicon_offset_cm1"])
        return metrics

    def _figures(self, ctx: RunContext, groups: dict[str, GroupCalibration]) -> None:
        import matplotlib.pyplot as plt

        own = [g for name, g in groups.items() if g.wavenumber is not None and g.wavenumber_from == name]
        if own:
            figure, axes = plt.subplots(len(own), 2, figsize=(11, 2.6 * len(own)), squeeze=False)
            for (curve, resid), g in zip(axes, own, strict=True):
                w = g.wavenumber
                lines = pd.DataFrame(w.lines)
                # the lines' range and, below it, the tangent down to the silicon band
                x = np.linspace(min(w.domain[0], SILICON_SHIFT - 100.0), w.domain[1], 400)
                # the window curves as a stitched spectrum of the instrument gets them, seams dotted
                corrected = w.neon_only(x, windows=True) + w.silicon_offset
                curve.plot(x, corrected - x, color="k", lw=1, label="correction (Neon + Si)")
                for seam in (win["stop"] for win in w.windows[:-1]):
                    curve.axvline(seam, color="0.6", lw=0.6, ls=":")
                used = lines["used"].astype(bool)
                curve.plot(
                    lines["measured"][used],
                    (lines["reference_shift"] - lines["measured"])[used],
                    "o",
                    ms=3,
                    label="Neon lines",
                )
                curve.set_ylabel("cm$^{-1}$")
                curve.set_title(f"{g.group}: calibrated − instrument axis", fontsize=9)
                resid.axhline(0, color="0.6", lw=0.8)
                resid.plot(lines["measured"][used], lines["residual"][used], "o", ms=3)
                resid.plot(
                    lines["measured"][~used],
                    lines["residual"][~used].clip(-3, 3),
                    "x",
                    ms=4,
                    color="r",
                    label="rejected",
                )
                resid.set_title(f"residuals, RMS {w.rms_residual:.3f} cm$^{{-1}}$", fontsize=9)
            axes[0, 0].legend(fontsize=7)
            axes[-1, 0].set_xlabel("instrument axis (cm$^{-1}$)")
            axes[-1, 1].set_xlabel("instrument axis (cm$^{-1}$)")
            figure.tight_layout()
            ctx.log_figure(figure, "wavenumber_calibration.png")
            plt.close(figure)
        curves = [g for g in groups.values() if g.intensity is not None]
        if curves:
            figure, ax = plt.subplots(figsize=(8, 4))
            for g in curves:
                ax.plot(g.intensity.shift, g.intensity.correction, lw=1, label=f"{g.group} ({g.intensity.srm})")
            ax.set_xlabel("Raman shift (cm$^{-1}$)")
            ax.set_ylabel("correction K (median 1)")
            ax.legend(fontsize=7)
            ctx.log_figure(figure, "intensity_correction.png")
            plt.close(figure)
