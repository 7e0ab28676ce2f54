"""The nested evaluator: tuning sees only outer training spectra; one candidate equals plain cross-validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.reporting import log_nested
from sensorbot.registry import CLASSIFIER, EVALUATOR, FEATURE, ConfigError, build
from sensorbot.spectra.evaluation import nested
from sensorbot.spectra.evaluation.engine import cross_validate
from sensorbot.spectra.model import SpectralSet

BASE = {
    "preprocess": {"steps": [{"name": "snv"}]},
    "feature": {"name": "pca", "variance": 0.95, "n_components": None},
    "classifier": {"name": "lda"},
}


def grouped_spectra(n_groups: int = 8, per_group: int = 6) -> SpectralSet:
    """Two classes (a band at 1000 cm⁻¹ higher in B), a per-group offset and slope, noise."""
    rng = np.random.default_rng(5)
    w = np.linspace(600.0, 1400.0, 120)
    rows, labels, groups = [], [], []
    for g in range(n_groups):
        offset, slope = rng.normal(0, 1), rng.normal(0, 1e-3)
        for k in range(per_group):
            cls = "B" if k % 2 else "A"
            band = (1.5 if cls == "B" else 1.0) * np.exp(-0.5 * ((w - 1000) / 10) ** 2)
            other = np.exp(-0.5 * ((w - 800) / 15) ** 2)
            rows.append(5 + offset + slope * (w - 1000) + band + other + rng.normal(0, 0.08, w.size))
            labels.append(cls)
            groups.append(f"g{g}")
    return SpectralSet(w, np.array(rows), np.array(labels), pd.DataFrame({"group": groups}))


def context(tmp_path: Path) -> RunContext:
    return RunContext(cfg=OmegaConf.create(BASE), output_dir=tmp_path)


def evaluator(**overrides: object) -> nested.NestedEvaluator:
    cfg = {
        "name": "nested",
        "outer": {"name": "leave_one_group_out", "key": "group"},
        "inner": {"name": "group_kfold", "key": "group", "n_splits": 3},
        "space": {
            "preprocess.steps.0.name": ["snv", "emsc"],
            "feature.n_components": [2, 4],
            "classifier": [{"name": "lda"}, {"name": "logistic", "C": 1.0}],
        },
        **overrides,
    }
    return build(EVALUATOR, cfg, where="evaluator")


def test_no_outer_test_spectrum_enters_tuning(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = grouped_spectra()
    ev = evaluator()
    seen: dict[str, list[np.ndarray]] = {}
    current: list[str] = []
    original_tune, original_cv = nested.NestedEvaluator.tune, nested.Prepared.cross_validate

    def recording_tune(self, data, fold, base, prepare):  # noqa: ANN001, ANN202 - same signature as tune
        current.append(fold.name)
        seen[fold.name] = []
        try:
            return original_tune(self, data, fold, base, prepare)
        finally:
            current.pop()

    def recording_cv(self, folds):  # noqa: ANN001, ANN202
        if current:  # inside an inner search: every index a candidate was fitted or scored on
            assert len(folds) == 3  # the inner folds
            seen[current[-1]].append(np.concatenate([np.concatenate([f.train, f.test]) for f in folds]))
        return original_cv(self, folds)

    monkeypatch.setattr(nested.NestedEvaluator, "tune", recording_tune)
    monkeypatch.setattr(nested.Prepared, "cross_validate", recording_cv)
    metrics = log_nested(context(tmp_path), ev, data, "test", fast=True)
    outer = ev.folds(data)
    assert len(seen) == len(outer) == 8
    n_candidates = 8
    for fold in outer:
        calls = seen[fold.name]
        assert len(calls) == n_candidates  # one inner cross-validation per candidate
        used = np.unique(np.concatenate(calls))
        assert np.intersect1d(used, fold.test).size == 0
        np.testing.assert_array_equal(used, np.sort(fold.train))
    chosen = pd.read_csv(tmp_path / "nested" / "chosen_per_fold.tsv", sep="\t")
    assert list(chosen["fold"]) == [f.name for f in outer]
    assert set(chosen["classifier"]) <= {'{"name": "lda"}', '{"name": "logistic", "C": 1.0}'}
    assert 0.5 < metrics["accuracy"] <= 1.0 and metrics["n_folds"] == 8
    spread = pd.read_csv(tmp_path / "nested" / "chosen_spread.tsv", sep="\t")
    assert set(spread["key"]) == {"preprocess.steps.0.name", "feature.n_components", "classifier"}
    for key in spread["key"]:
        assert metrics[f"nested.chosen.{key}.n_distinct"] == chosen[key].nunique()
    table = pd.read_csv(tmp_path / "nested" / "non_nested_scores.tsv", sep="\t")
    assert len(table) == n_candidates
    assert metrics["non_nested.best_balanced_accuracy"] == pytest.approx(table["balanced_accuracy"].max())
    best = metrics["non_nested.best_balanced_accuracy"]
    assert metrics["optimism"] == pytest.approx(best - metrics["balanced_accuracy"])


def test_single_candidate_equals_plain_cross_validation(tmp_path: Path) -> None:
    data = grouped_spectra()
    ev = evaluator(space={"classifier.solver": ["svd"]}, report_non_nested=False)
    metrics = log_nested(context(tmp_path), ev, data, "test", fast=True)
    X, _ = build_snv(data)
    plain = cross_validate(
        X, data.labels, ev.folds(data), build(FEATURE, BASE["feature"]), build(CLASSIFIER, BASE["classifier"])
    )
    predictions = pd.read_csv(tmp_path / "predictions.tsv", sep="\t").sort_values("index")
    np.testing.assert_array_equal(predictions["predicted"].to_numpy(), plain.predicted)
    assert metrics["accuracy"] == pytest.approx(np.mean(plain.predicted == data.labels))


def build_snv(data: SpectralSet) -> tuple[np.ndarray, np.ndarray]:
    from sensorbot.spectra.preprocessing import Pipeline

    return Pipeline.from_config(BASE["preprocess"]).fit_transform(data.intensities, data.wavenumbers)


def test_optuna_search_runs_n_trials_per_fold(tmp_path: Path) -> None:
    data = grouped_spectra(n_groups=6)
    ev = evaluator(
        search="optuna",
        n_trials=3,
        space={"feature.n_components": {"low": 1, "high": 5}, "classifier.solver": ["svd", "lsqr"]},
    )
    metrics = log_nested(context(tmp_path), ev, data, "test", fast=True)
    inner = pd.read_csv(tmp_path / "nested" / "inner_scores.tsv", sep="\t")
    assert inner.groupby("fold").size().tolist() == [3] * 6
    assert metrics["nested.n_candidates_per_fold"] == 3 and "non_nested.best_accuracy" not in metrics


def test_grid_ranges_and_bad_spaces() -> None:
    assert nested.expand_values("k", {"low": 5, "high": 25, "step": 10}) == [5, 15, 25]
    assert nested.expand_values("k", {"low": 1.0, "high": 100.0, "num": 3, "log": True}) == pytest.approx([1, 10, 100])
    with pytest.raises(ConfigError, match=r"evaluator\.space\.k: a grid needs 'step' or 'num'"):
        nested.expand_values("k", {"low": 1, "high": 3})
    with pytest.raises(ConfigError, match="must start with one of preprocess, feature, classifier"):
        evaluator(space={"dataset.path": ["x"]})
    data = grouped_spectra(n_groups=4)
    with pytest.raises(ConfigError, match="no parameter 'no_such_param'"):
        log_nested(
            RunContext(cfg=OmegaConf.create(BASE), output_dir=Path("/nonexistent")),
            evaluator(space={"classifier.no_such_param": [1]}),
            data,
            "t",
            fast=True,
        )


def test_nested_through_the_app_logs_to_mlflow(sensorbot_app) -> None:  # noqa: ANN001 - fixture
    result = sensorbot_app("experiment=raman_evaluate_rampp", "evaluator=nested_rampp")
    assert result.returncode == 0, result.output[-3000:]
    run = result.client().get_run(result.run_id)
    assert {"accuracy", "balanced_accuracy", "non_nested.best_balanced_accuracy", "optimism"} <= set(run.data.metrics)
    assert run.data.metrics["nested.chosen.classifier.n_distinct"] == 1  # one outer fold
    files = {a.path for a in result.client().list_artifacts(result.run_id, "nested")}
    assert {"nested/chosen_per_fold.tsv", "nested/chosen_spread.tsv", "nested/non_nested_scores.tsv"} <= files
