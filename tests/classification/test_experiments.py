"""The classification experiments through RunContext (no tracking) and end to end through the app."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from sensorbot.declared_defaults import load_option
from sensorbot.experiments.base import RunContext
from sensorbot.registry import EXPERIMENT, ConfigError, build

REPO = Path(__file__).resolve().parents[2]


def conf(group: str, option: str) -> dict:
    return load_option(REPO / "conf" / group / f"{option}.yaml")


def context(tmp_path: Path, **nodes: object) -> RunContext:
    cfg = {
        "seed": 0,
        "dataset": conf("dataset", "rampp"),
        "preprocess": {"steps": []},
        "feature": conf("feature", "pca"),
        "classifier": conf("classifier", "lda"),
        "evaluator": conf("evaluator", "rampp_water"),
        **nodes,
    }
    return RunContext(cfg=OmegaConf.create(cfg), output_dir=tmp_path)


def test_raman_evaluate_rampp_water_split(tmp_path: Path) -> None:
    experiment = build(EXPERIMENT, {"name": "raman_evaluate"})
    metrics = experiment.run(context(tmp_path))
    # 54 sea-water spectra of 11 polymers; the RaMPP README's crude PCA+LDA scores 0.96
    assert metrics["n_spectra_tested"] == 54 and metrics["n_classes"] == 11
    assert metrics["accuracy"] >= 0.9
    table = pd.read_csv(tmp_path / "predictions.tsv", sep="\t")
    assert (table["water"] == "SW").all() and len(table) == 54
    assert np.isclose(table["correct"].mean(), metrics["accuracy"])
    for figure in ("evaluation_pie_charts.png", "evaluation_confusion_matrix.png"):
        assert (tmp_path / "figures" / figure).stat().st_size > 0
    confusion = pd.read_csv(tmp_path / "confusion_matrix.tsv", sep="\t", index_col=0)
    assert confusion.to_numpy().sum() == 54


def test_raman_loo_relabel_and_select(tmp_path: Path) -> None:
    experiment = build(
        EXPERIMENT,
        {
            "name": "raman_loo",
            "select": {"label": ["PE", "PP", "PS"]},
            "relabel": {"PE": "polyolefin", "PP": "polyolefin"},
        },
    )
    metrics = experiment.run(context(tmp_path))
    table = pd.read_csv(tmp_path / "predictions.tsv", sep="\t")
    assert set(table["true"]) == {"polyolefin", "PS"}
    assert metrics["n_folds"] == len(table) == metrics["n_spectra_tested"]
    assert "accuracy.polyolefin" in metrics


def test_bad_selection_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no metadata field 'lake'"):
        build(EXPERIMENT, {"name": "raman_evaluate", "select": {"lake": ["x"]}}).run(context(tmp_path))


def test_raman_train_predictions_and_bundle(tmp_path: Path) -> None:
    from sensorbot.spectra.model_bundle import SpectralModel

    experiment = build(
        EXPERIMENT, {"name": "raman_train", "train": {"water": ["FW", "ref"]}, "test": {"water": ["SW"]}}
    )
    metrics = experiment.run(context(tmp_path, classifier=conf("classifier", "svm")))
    assert metrics["n_train"] == 75 and metrics["n_test"] == 54 and metrics["test_accuracy"] >= 0.9
    model = SpectralModel.load(tmp_path / "model_bundle" / "spectral_model.skops")
    test = pd.read_csv(tmp_path / "predictions_test.tsv", sep="\t")
    assert list(model.classes) == sorted(set(test["true"]))


@pytest.mark.slow
def test_app_train_then_classify_reproduces_predictions(sensorbot_app) -> None:
    """raman_train logs a pyfunc model; raman_classify reloads it by run id: identical predictions."""
    trained = sensorbot_app("experiment=raman_train", "classifier=mlp")
    assert trained.returncode == 0, trained.output[-3000:]
    # The held-out sea-water spectra hold RaMPP's two copies of fresh-water training spectra.
    assert trained.metrics["n_identical_pairs"] == 2.0 and trained.metrics["n_leaked_test_spectra"] == 2.0
    assert "PS V1" in (trained.output_dir / "leaks.tsv").read_text()
    classify_dir = trained.output_dir.parent / "classify"
    classified = sensorbot_app(
        "experiment=raman_classify",
        f"task.model={trained.run_id}",
        "+task.select.water=[SW]",
        f"hydra.run.dir={classify_dir}",
    )
    assert classified.returncode == 0, classified.output[-3000:]
    at_training = pd.read_csv(trained.output_dir / "predictions_test.tsv", sep="\t")
    restored = pd.read_csv(classify_dir / "predictions.tsv", sep="\t")
    np.testing.assert_array_equal(restored["predicted"], at_training["predicted"])
    np.testing.assert_array_equal(restored["confidence_percent"], at_training["confidence_percent"])
    metrics = json.loads((classify_dir / "metrics.json").read_text())
    assert metrics["accuracy"] == trained.metrics["test_accuracy"] and metrics["n_spectra"] == 54
