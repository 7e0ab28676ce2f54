"""``raman_train``: fit preprocessing + features + classifier on chosen spectra and log one loadable model.

Seed §3.5.4: models are trained on selected groups, saved and restored so results are
reproducible, and applied to new spectra. The logged MLflow ``pyfunc`` model takes raw spectra with
their axis (a wide table, one column per wavenumber in cm⁻¹) and returns class, confidence (%) and
probabilities; ``raman_classify`` applies it. The training-time predictions are logged too
(``predictions_train.tsv``, and ``predictions_test.tsv`` for spectra matching ``test``).
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import numpy as np
from sklearn.metrics import accuracy_score, balanced_accuracy_score

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.reporting import build_pipeline, component_title, log_leaks
from sensorbot.registry import EXPERIMENT, ConfigError, to_plain
from sensorbot.registry.declare import declared
from sensorbot.spectra.classification import Selection
from sensorbot.spectra.evaluation.leaks import find_leaks, spectrum_ids
from sensorbot.spectra.model_bundle import PYFUNC_CODE, fit_spectral_model

log = logging.getLogger(__name__)


@EXPERIMENT.register("raman_train")
@declared
class RamanTrain(Selection, Experiment):
    """Train on the selected spectra matching ``train`` (all if null); optionally test on ``test``.

    ``train``/``test`` are metadata filters like ``{water: [FW, ref]}`` and must not overlap;
    ``select``/``exclude``/``label_key``/``relabel``/``resample`` as in ``raman_evaluate``.
    ``model_name`` is the artifact path of the logged model.
    """

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
        "preprocess": "pipeline",
        "feature": "feature",
        "classifier": "classifier",
    }

    train: dict[str, Any] | None = None
    test: dict[str, Any] | None = None
    model_name: str = "model"

    def run(self, ctx: RunContext) -> dict[str, float]:
        data = self.selected(ctx.build("dataset").load())
        try:
            train_mask = data.where(**self.train) if self.train else np.ones(len(data), dtype=bool)
            test_mask = data.where(**self.test) if self.test else np.zeros(len(data), dtype=bool)
        except KeyError as exc:
            raise ConfigError(f"task.train/task.test: {exc.args[0]}") from None
        if not train_mask.any():
            raise ConfigError(f"task.train: {self.train} selects no spectra")
        if (train_mask & test_mask).any():
            raise ConfigError(f"task.train {self.train} and task.test {self.test} overlap")
        title = component_title(ctx)
        info = {
            "title": title,
            "classes": sorted(set(data.labels[train_mask].tolist())),
            "n_train": int(train_mask.sum()),
            "config": to_plain(ctx.cfg),
        }
        train_set = data.subset(train_mask)
        model, failures = fit_spectral_model(
            train_set, build_pipeline(ctx), ctx.build("feature"), ctx.build("classifier"), info
        )
        metrics: dict[str, float] = {"n_train": float(len(train_set)), "n_train_failures": float(len(failures))}
        n_features = getattr(model.estimator.named_steps["feature"], "n_components_", None)
        if n_features is not None:
            metrics["n_features"] = float(n_features)
        for part, mask in (("train", train_mask), ("test", test_mask)):
            if not mask.any():
                continue
            subset = data.subset(mask)
            prediction = model.predict(subset.wavenumbers, subset.intensities)
            table = prediction.frame()
            table.insert(0, "true", subset.labels)
            table.insert(0, "name", subset.metadata.get("name", range(len(subset))))
            ctx.log_text(table.to_csv(sep="\t", index=False), f"predictions_{part}.tsv")
            ok = prediction.predicted != ""
            metrics[f"{part}_accuracy"] = float(accuracy_score(subset.labels[ok], prediction.predicted[ok]))
            metrics[f"{part}_balanced_accuracy"] = float(
                balanced_accuracy_score(subset.labels[ok], prediction.predicted[ok])
            )
            metrics[f"n_{part}"] = float(mask.sum())
        if test_mask.any():
            split = [(np.flatnonzero(train_mask), np.flatnonzero(test_mask))]
            metrics.update(log_leaks(ctx, find_leaks(data.intensities, split, spectrum_ids(data))))
        path = model.save(ctx.artifact_path(f"{self.model_name}_bundle/spectral_model.skops"))
        uri = ctx.log_pyfunc_model(str(PYFUNC_CODE), self.model_name, artifacts={"bundle": str(path)})
        ctx.log_json(
            {"model_uri": uri, "bundle": str(path), **{k: v for k, v in info.items() if k != "config"}},
            "model_info.json",
        )
        log.info("%s trained on %d spectra; model at %s", title, len(train_set), uri or path)
        return metrics
