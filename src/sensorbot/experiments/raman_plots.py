"""``raman_plots``: any list of figures (``conf/plot/*.yaml``) of any dataset and preprocessing (seed §3.5.5).

The ``plot`` config node maps figure names to plot components; each is built from the ``plot`` registry,
rendered from the run's :class:`~sensorbot.spectra.plots.base.PlotInputs` and logged as
``figures/<name>.png`` (MLflow) and ``.svg``::

    plot:
      group_means: {name: group_means, interval: sd196}
      lda_scores: {name: score_scatter, space: lda, x: 1, y: 2}

``sensorbot experiment=raman_plots plot=interpretation``, ``plot.group_means.interval=sem`` or
``~plot.pie_charts`` change the list from the command line. Results that only some figures need are
computed on demand: the evaluation (``evaluator`` + ``feature`` + ``classifier``, for confusion matrix and
pie charts), peak characterization (``peaks``), discriminating regions (``discriminate``) and the band
table (``bands``). A figure whose inputs the run cannot provide is skipped with its reason in
``figures/figures.json`` (metric ``n_figures_skipped``); a mistake in a plot's config is an error.

The helpers here (:func:`build_plots`, :func:`prepare_inputs`, :func:`render_plots`) are shared by ``raman_peaks`` and
``raman_discriminate``.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Mapping
from typing import Annotated, Any, ClassVar

import numpy as np
from omegaconf import OmegaConf

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.reporting import build_pipeline, save_figure
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.classification import Selection, evaluate, preprocess_once
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.plots.base import GroupColors, Plot, PlotInputs, PlotSkipped

log = logging.getLogger(__name__)


def safe_stem(name: str) -> str:
    """A file-name-safe version of a figure or group name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("_") or "figure"


def has_node(ctx: RunContext, key: str) -> bool:
    return OmegaConf.select(ctx.cfg, key) is not None


def _background_provider(pipeline: Any, raw: SpectralSet) -> Callable[[], Callable]:
    """Provider of ``rows -> (axis, step input, background)``: the first background step's estimate.

    The fitted pipeline is re-run on the requested rows only, stopping at the first step that exposes
    ``background_`` (adaptive minmax, modpoly, ...), so the background is drawn on the axis and scale of
    that step's input. ``(axis, None, None)`` when no step estimates a background.
    """

    def provide() -> Callable:
        def background_of(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
            current, axis = raw.intensities[rows], raw.wavenumbers
            for step in pipeline.steps_ if pipeline is not None else []:
                out, new_axis = step.transform(current, axis)
                background = getattr(step, "background_", None)
                if background is not None:
                    return axis, current, np.asarray(background)
                current, axis = out, new_axis
            return raw.wavenumbers, None, None

        return background_of

    return provide


def prepare_inputs(
    ctx: RunContext, data: SpectralSet, colors: Mapping[str, str] | None = None
) -> tuple[PlotInputs, dict[int, str]]:
    """Preprocess ``data`` (``preprocess`` node; none = as loaded) and gather the plot inputs and providers.

    Returns the inputs (spectra that failed preprocessing are left out of both ``raw`` and ``spectra``)
    and the failures (index into ``data`` → reason).
    """
    pipeline = build_pipeline(ctx)
    processed, failures = preprocess_once(pipeline, data)
    if failures:
        log.warning("%d spectra failed preprocessing and are not plotted", len(failures))
    kept = np.setdiff1d(np.arange(len(data)), np.fromiter(failures, int, len(failures)))
    raw = data.subset(kept) if pipeline is not None and len(pipeline) else None
    inputs = PlotInputs(processed, GroupColors(data.labels, colors), raw)
    if raw is not None:
        inputs.providers["background"] = _background_provider(pipeline, raw)
    if all(has_node(ctx, k) for k in ("evaluator", "feature", "classifier")):
        inputs.providers["evaluation"] = lambda: _evaluation(ctx, data, pipeline)
    if has_node(ctx, "peaks"):
        inputs.providers["peak_analysis"] = lambda: ctx.build("analysis", key="peaks")
        inputs.providers["peaks"] = lambda: inputs.need("peak_analysis", "peaks").analyse(processed)
    if has_node(ctx, "bands"):
        inputs.providers["bands"] = lambda: ctx.build("analysis", key="bands")
    if has_node(ctx, "discriminate"):
        inputs.providers["regions"] = lambda: _regions(ctx, processed)
    return inputs, failures


def _evaluation(ctx: RunContext, data: SpectralSet, pipeline: Any) -> tuple[np.ndarray, np.ndarray]:
    evaluator = ctx.build("evaluator")
    try:
        result, _, _ = evaluate(data, pipeline, ctx.build("feature"), ctx.build("classifier"), evaluator)
    except ConfigError as exc:
        raise PlotSkipped(f"the evaluation for the evaluation plots failed: {exc}") from None
    log.info("evaluation for plots (%s): accuracy %.4f", evaluator.kind, np.mean(result.labels == result.predicted))
    return result.labels[result.tested], result.predicted[result.tested]


def _regions(ctx: RunContext, processed: SpectralSet) -> Any:
    analysis = ctx.build("analysis", key="discriminate")
    try:
        return analysis.analyse(processed)
    except ConfigError as exc:
        raise PlotSkipped(str(exc)) from None


def build_plots(ctx: RunContext, key: str = "plot") -> dict[str, Plot]:
    """Build every plot component of the config node ``key`` (figure name → plot config); ``None`` entries are
    dropped. Called before any data is loaded, so a mistake in a plot's config fails the run at once."""
    node = ctx.node(key) if has_node(ctx, key) else {}
    if not isinstance(node, Mapping):
        raise ConfigError(
            f"{key} (in {ctx.source_of(key)}): expected a mapping of figure names to plot configs "
            f"({{group_means: {{name: group_means}}, ...}}), got {type(node).__name__}"
        )
    return {str(stem): ctx.build_node("plot", spec, where=f"{key}.{stem}") for stem, spec in node.items() if spec}


def render_plots(ctx: RunContext, inputs: PlotInputs, plots: Mapping[str, Plot]) -> dict[str, Any]:
    """Render and log every plot; returns the manifest (figures, skipped with reasons, colours), also logged."""
    figures: dict[str, list[str]] = {}
    skipped: dict[str, str] = {}
    for stem, plot in plots.items():
        try:
            figure = plot.render(inputs)
        except PlotSkipped as exc:
            skipped[stem] = str(exc)
            log.warning("figure %s skipped: %s", stem, exc)
            continue
        paths = save_figure(ctx, figure, safe_stem(stem))
        figures[stem] = [str(p.relative_to(ctx.output_dir)) for p in paths]
    manifest = {"figures": figures, "skipped": skipped, "colors": inputs.colors.as_dict()}
    ctx.log_json(manifest, "figures/figures.json")
    log.info("%d figures logged, %d skipped", len(figures), len(skipped))
    return manifest


@EXPERIMENT.register("raman_plots")
@declared
class RamanPlots(Selection, Experiment):
    """Load, select and preprocess spectra, then draw the figures listed under ``plot``.

    ``select``/``exclude``/``label_key``/``relabel``/``resample`` choose spectra and labels as in the
    classification experiments (:class:`~sensorbot.spectra.classification.Selection`); ``colors`` pins
    group colours (group → matplotlib colour), the other groups get stable palette colours.
    """

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
        "preprocess": "pipeline",
        "feature": "feature",
        "classifier": "classifier",
        "evaluator": "evaluator",
        "discriminate": "analysis",
        "peaks": "analysis",
        "bands": "analysis",
        "plot": "plots",
    }

    colors: Annotated[
        dict[str, str] | None,
        Doc("e.g. {Normal: tab:green, Karzinom: tab:red}; other groups get stable palette colours"),
    ] = None

    def run(self, ctx: RunContext) -> dict[str, float]:
        plots = build_plots(ctx)
        data = self.selected(ctx.build("dataset").load())
        inputs, failures = prepare_inputs(ctx, data, self.colors)
        manifest = render_plots(ctx, inputs, plots)
        return {
            "n_figures": float(len(manifest["figures"])),
            "n_figures_skipped": float(len(manifest["skipped"])),
            "n_spectra": float(len(inputs.spectra)),
            "n_groups": float(len(inputs.spectra.classes)),
            "n_preprocessing_failures": float(len(failures)),
        }
