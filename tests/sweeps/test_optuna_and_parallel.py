"""Sweeps at scale: Optuna search logs trials as children and the best parameters on the parent;
a parallel 16-job sweep on the embedded SQLite store loses no run."""

from __future__ import annotations

import pytest


def _parent_and_children(result):
    runs = result.runs()
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    assert len(parents) == 1, [r.info.run_name for r in parents]
    return parents[0], children


def test_optuna_trials_are_child_runs_and_the_parent_holds_the_best(sensorbot_app) -> None:
    result = sensorbot_app("experiment=tune_raman_svm", "hydra.sweeper.n_trials=3", multirun=True)
    assert result.returncode == 0, result.output
    parent, children = _parent_and_children(result)
    assert len(children) == 3 and all(c.info.status == "FINISHED" for c in children)
    best = max(children, key=lambda c: c.data.metrics["balanced_accuracy"])
    assert parent.data.metrics["best_balanced_accuracy"] == pytest.approx(best.data.metrics["balanced_accuracy"])
    assert float(parent.data.params["best.classifier.C"]) == pytest.approx(float(best.data.params["classifier.C"]))
    assert parent.data.params["best.classifier.gamma"] == best.data.params["classifier.gamma"]
    variances = {c.data.params["feature.variance"] for c in children}
    assert len(variances) == 3, "Optuna should have proposed a different PCA variance per trial"
    # parent and trials in the experiment file's MLflow experiment, not the included raman_baseline's
    experiment = result.client().get_experiment_by_name("tune_raman_svm")
    assert {r.info.experiment_id for r in [parent, *children]} == {experiment.experiment_id}
    assert parent.data.tags["sensorbot.jobs"] == "0 FINISHED; 1 FINISHED; 2 FINISHED"


@pytest.mark.slow
def test_sixteen_parallel_jobs_with_one_failure_lose_no_run(sensorbot_app) -> None:
    # 500 neighbours passes every check before the run; the 75 training spectra refute it in the run
    neighbours = ",".join(["1", "500", *[str(1 + i) for i in range(1, 15)]])
    result = sensorbot_app(
        "hydra/launcher=joblib", "hydra.launcher.n_jobs=4", f"classifier.n_neighbors={neighbours}", "classifier=knn",
        multirun=True, timeout=900,
    )  # fmt: skip
    assert result.returncode != 0
    parent, children = _parent_and_children(result)
    assert len(children) == 16
    finished = [c for c in children if c.info.status == "FINISHED"]
    failed = [c for c in children if c.info.status == "FAILED"]
    assert len(finished) == 15 and len(failed) == 1
    assert failed[0].data.params["classifier.n_neighbors"] == "500"
    for child in finished:
        assert {"accuracy", "balanced_accuracy", "n_test"} <= set(child.data.metrics)
        assert child.data.params["classifier.name"] == "knn" and "seed" in child.data.params
    assert len({c.data.params["classifier.n_neighbors"] for c in children}) == 16
    assert parent.info.status == "FAILED" and parent.data.tags["sensorbot.n_failed_jobs"] == "1"
