"""``preprocess_only``: load a dataset, run a preprocessing pipeline, log the processed spectra (seed §3.5.3).

Writes ``processed/spectra.csv`` (wide table: metadata, label, one column per wavenumber in cm⁻¹),
``processed/failures.json`` (spectra that failed, by index, with the step and reason), and
``figures/preprocess_sample.png``: for a sample of spectra, the raw spectrum, the input of every
background step with its fitted background, and the final result. The per-spectrum diagnostics of an
adaptive-minmax step (FS ratio, order, and for each of its five fits the iteration count and why it
stopped) go to ``processed/background_fit_step<i>.tsv`` (``i``: the step's position in the pipeline).
"""

from __future__ import annotations

import logging
import time
from typing import Annotated, Any, ClassVar

import numpy as np

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.preprocessing import Pipeline

log = logging.getLogger(__name__)


@EXPERIMENT.register("preprocess_only")
@declared
class PreprocessOnly(Experiment):
    """Preprocess the ``dataset`` with the ``preprocess`` pipeline; ``n_plot`` spectra go into the figure."""

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
        "preprocess": "pipeline",
    }

    n_plot: Annotated[int, Ge(0), Doc("spectra drawn before/after")] = 4

    def run(self, ctx: RunContext) -> dict[str, float]:
        data: SpectralSet = ctx.build("dataset").load()
        pipeline = Pipeline.from_config(ctx.node("preprocess"), where="preprocess", source=ctx.source_of("preprocess"))
        log.info("preprocessing %d spectra x %d points:\n%s", len(data), data.n_points, pipeline.describe())
        start = time.perf_counter()
        X, axis = pipeline.fit_transform(data.intensities, data.wavenumbers)
        seconds = time.perf_counter() - start
        processed = SpectralSet(axis, X, data.labels, data.metadata)
        path = ctx.artifact_path("processed/spectra.csv")
        processed.to_pandas().to_csv(path, index=False)
        ctx.log_artifact(path, "processed")
        ctx.log_json({str(k): v for k, v in pipeline.failures_.items()}, "processed/failures.json")
        self._log_background_fits(ctx, pipeline, data)
        sample = self._sample(data, pipeline.failures_)
        if sample.size:
            import matplotlib.pyplot as plt

            figure = self._figure(pipeline, data, sample)
            ctx.log_figure(figure, "preprocess_sample.png")
            plt.close(figure)
        return {
            "n_spectra": float(len(data)),
            "n_failed": float(len(pipeline.failures_)),
            "n_points_in": float(data.n_points),
            "n_points_out": float(axis.size),
            "preprocess_s": seconds,
            "spectra_per_s": len(data) / seconds if seconds > 0 else float("nan"),
        }

    def _sample(self, data: SpectralSet, failures: dict[int, str]) -> np.ndarray:
        ok = np.array([i for i in range(len(data)) if i not in failures], dtype=np.int64)
        if ok.size <= self.n_plot:
            return ok
        return ok[np.linspace(0, ok.size - 1, self.n_plot).round().astype(np.int64)]

    def _log_background_fits(self, ctx: RunContext, pipeline: Pipeline, data: SpectralSet) -> None:
        """Per-spectrum diagnostics of every step that has them (adaptive minmax: FS ratio, order, and
        per fit its iteration count and stop reason) as ``processed/background_fit_step<i>.tsv``."""
        for i, step in enumerate(pipeline.steps_):
            diagnostics = getattr(step, "diagnostics", None)
            if diagnostics is None:
                continue
            table = diagnostics()
            if len(table) != len(data):
                continue
            table.insert(0, "label", data.labels)
            table.insert(0, "index", np.arange(len(data)))
            path = ctx.artifact_path(f"processed/background_fit_step{i}.tsv")
            # 17 significant digits: the FS ratio as computed, so that it can be compared exactly.
            table.to_csv(path, sep="\t", index=False, float_format="%.17g")
            ctx.log_artifact(path, "processed")

    def _figure(self, pipeline: Pipeline, data: SpectralSet, sample: np.ndarray) -> Any:
        """A matplotlib figure: per sampled spectrum, raw + backgrounds (left), the result (right)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        stages = pipeline.trace(data.intensities[sample], data.wavenumbers)
        fig, axes = plt.subplots(
            sample.size, 2, figsize=(13, 2.6 * sample.size + 0.6), squeeze=False, layout="constrained"
        )
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for row, index in enumerate(sample):
            left, right = axes[row]
            left.plot(data.wavenumbers, data.intensities[index], lw=0.7, color="0.3", label="raw")
            k = 0
            for step, X_in, axis_in in stages[:-1]:
                background = getattr(step, "background_", None)
                if background is not None and background.shape == X_in.shape:
                    left.plot(
                        axis_in, X_in[row], lw=0.6, alpha=0.8, color=colors[k % 10], label=f"input of {step.step_name}"
                    )
                    left.plot(
                        axis_in,
                        background[row],
                        lw=1.2,
                        color=colors[(k + 1) % 10],
                        label=f"{step.step_name} background",
                    )
                    k += 2
            left.set_title(f"{index}: {data.labels[index]}", fontsize=9)
            left.set_ylabel("Intensity, raw (a.u.)")
            _, X_out, axis_out = stages[-1]
            right.plot(axis_out, X_out[row], lw=0.8, color="0.15", label="processed")
            right.set_title("processed", fontsize=9)
            right.set_ylabel("Intensity, processed (a.u.)")
            right.legend(
                handles=[*left.get_legend_handles_labels()[0], *right.get_lines()],
                fontsize=7,
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
                borderaxespad=0.0,
            )
        for ax in axes[-1]:
            ax.set_xlabel("Raman shift (cm$^{-1}$)")
        return fig
