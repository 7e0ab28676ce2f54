"""``raman_classify``: load a model logged by ``raman_train`` and classify new spectra (seed §3.5.4).

``model`` is an MLflow model URI (``runs:/<run id>/model``, ``models:/<name>/<version>``), a bare
run id (its ``model`` artifact), or a local path (an MLflow model folder, or the skops bundle
``spectral_model.skops``); the skops bundle is read directly and a folder carrying a pickle is
refused (nothing from the folder is unpickled or run). The spectra come from any ``dataset``
option. Writes ``predictions.tsv`` (one row per spectrum: metadata, predicted class, confidence %,
probabilities, failure) and ``summary.tsv`` (spectra per predicted class); if the spectra carry
labels among the model's classes, also the accuracy.
"""

from __future__ import annotations

import logging
from typing import Annotated, ClassVar

import numpy as np
import pandas as pd

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.checks import check_model_file
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.classification import Selection
from sensorbot.spectra.model_bundle import SpectralModel
from sensorbot.spectra.model_folder import load_spectral_model

log = logging.getLogger(__name__)


def load_model(reference: str, tracking_uri: str | None, key: str = "task.model") -> SpectralModel:
    """The trained model ``reference`` names (see :func:`~sensorbot.spectra.model_folder.load_spectral_model`)."""
    return load_spectral_model(reference, tracking_uri, key)


@EXPERIMENT.register("raman_classify")
@declared
class RamanClassify(Selection, Experiment):
    """Classify the selected spectra of the configured dataset with a trained model."""

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
    }

    model: Annotated[str, Doc("the model: MLflow URI, run id or .skops path")]

    def check_relations(self) -> None:
        if not self.model:
            raise ValueError("raman_classify: task.model must name a model (URI, run id or path)")
        check_model_file("model", self.model)

    def run(self, ctx: RunContext) -> dict[str, float]:
        tracking_uri = ctx.tracking_uri
        model = load_model(self.model, tracking_uri)
        data = self.selected(ctx.build("dataset").load())
        out = model.predict(data.wavenumbers, data.intensities).frame()
        table = pd.concat([data.metadata.reset_index(drop=True), out.reset_index(drop=True)], axis=1)
        table.insert(0, "label", data.labels)
        ctx.log_text(table.to_csv(sep="\t", index=False), "predictions.tsv")
        predicted = out["predicted"].to_numpy().astype(str)
        ok = predicted != ""
        summary = pd.Series(predicted[ok]).value_counts().rename_axis("predicted").reset_index(name="n_spectra")
        ctx.log_text(summary.to_csv(sep="\t", index=False), "summary.tsv")
        metrics = {
            "n_spectra": float(len(data)),
            "n_failed": float((~ok).sum()),
            "mean_confidence_percent": float(np.nanmean(out["confidence_percent"])) if ok.any() else float("nan"),
        }
        known = np.isin(data.labels, [c[2:] for c in out.columns if c.startswith("p_")]) & ok
        if known.any():
            metrics["accuracy"] = float(np.mean(predicted[known] == data.labels[known]))
            metrics["n_labelled"] = float(known.sum())
        log.info("classified %d spectra with %s: %s", len(data), self.model, dict(summary.values.tolist()))
        return metrics
