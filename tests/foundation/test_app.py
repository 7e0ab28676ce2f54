"""The ``sensorbot`` app end to end: tracked runs, metrics.json, loadable models, sweeps, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorbot.registry import DATASET, build
from sensorbot.spectra.binning import resample
from tests.conftest import run_app, store_runs, store_uri


@pytest.fixture(scope="module")
def store_with_a_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store holding one finished run, shared by the bad-input tests (none of which may change it)."""
    root = tmp_path_factory.mktemp("store")
    result = run_app(root, "classifier=knn")
    assert result.returncode == 0, result.output
    return root


def test_default_run_writes_metrics_and_a_tracked_run_with_a_loadable_model(sensorbot_app) -> None:
    result = sensorbot_app()
    assert result.returncode == 0, result.output
    assert result.metrics["accuracy"] > 0.9
    # 54 sea-water spectra, two of them byte-identical copies of fresh-water training spectra (RaMPP's
    # PS V1 = PS V3, PA V1 = PA V2): the default scores the 52 others and logs both figures.
    assert result.metrics["n_test"] == 52.0 and result.metrics["n_leaked_test_spectra"] == 2.0
    assert result.metrics["accuracy"] == result.metrics["accuracy_without_leaks"]
    assert "sensorbot raman_baseline: accuracy=" in result.output and result.run_id in result.output

    run = result.client().get_run(result.run_id)
    assert run.info.status == "FINISHED"
    assert run.data.params["task.name"] == "raman_baseline"
    assert run.data.params["classifier.name"] == "lda"
    assert run.data.params["seed"] == "0"
    assert run.data.metrics["accuracy"] == pytest.approx(result.metrics["accuracy"])
    assert run.data.tags["sensorbot.experiment"] == "raman_baseline"
    artifacts = {a.path for a in result.client().list_artifacts(result.run_id)}
    assert {"resolved_config.yaml", "metrics.json", "predictions.tsv"} <= artifacts

    import mlflow.sklearn

    mlflow.set_tracking_uri(result.tracking_uri)
    model_uri = next(
        line.split("model logged at ")[1].strip() for line in result.output.splitlines() if "model logged at" in line
    )
    model = mlflow.sklearn.load_model(model_uri)
    data = build(DATASET, {"name": "rampp"}).load()
    _, X, report = resample(data.wavenumbers, data.intensities, 200.0, 3400.0, 2.0, mode="interpolate")
    test = data.subset(report.kept).where(water=["SW"])
    predicted = model.predict(X[test])
    rows = [line.split("\t") for line in (result.output_dir / "predictions.tsv").read_text().splitlines()[1:]]
    assert list(predicted) == [r[2] for r in rows]
    truth = data.subset(report.kept).labels[test]
    assert np.mean(predicted == truth) == pytest.approx(result.metrics["accuracy_with_leaks"])
    leaked = np.array([r[3] == "true" for r in rows])
    assert leaked.sum() == 2
    assert np.mean(predicted[~leaked] == truth[~leaked]) == pytest.approx(result.metrics["accuracy"])


def _sweep_runs(result):
    runs = result.runs()
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    return parents, children


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_a_2x2_sweep_is_one_parent_with_four_finished_children(sensorbot_app, launcher: str) -> None:
    extra = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"] if launcher == "joblib" else []
    result = sensorbot_app(*extra, "classifier=lda,knn", "seed=1,2", multirun=True)
    assert result.returncode == 0, result.output
    parents, children = _sweep_runs(result)
    assert len(parents) == 1 and len(children) == 4
    parent = parents[0]
    assert parent.info.status == "FINISHED"
    assert parent.data.tags["sensorbot.n_jobs"] == "4" and parent.data.tags["sensorbot.n_failed_jobs"] == "0"
    sweep_id = parent.data.tags["sensorbot.sweep_id"]
    combos = set()
    for child in children:
        assert child.info.status == "FINISHED"
        assert child.data.tags["mlflow.parentRunId"] == parent.info.run_id
        assert child.data.tags["sensorbot.sweep_id"] == sweep_id
        assert "accuracy" in child.data.metrics
        combos.add((child.data.params["classifier.name"], child.data.params["seed"]))
        assert child.data.tags["sensorbot.overrides"].startswith(f"classifier={child.data.params['classifier.name']}")
    assert combos == {("lda", "1"), ("lda", "2"), ("knn", "1"), ("knn", "2")}


def test_a_sweep_with_a_failing_job_marks_that_child_and_the_parent_failed(sensorbot_app) -> None:
    # 500 neighbours is a valid setting that only the data refute (75 training spectra): the job fails in its run
    result = sensorbot_app("classifier=knn", "classifier.n_neighbors=1,500", multirun=True)
    assert result.returncode != 0
    parents, children = _sweep_runs(result)
    assert len(parents) == 1 and len(children) == 2
    status = {c.data.params["classifier.n_neighbors"]: c.info.status for c in children}
    assert status == {"1": "FINISHED", "500": "FAILED"}
    assert parents[0].info.status == "FAILED"
    assert parents[0].data.tags["sensorbot.n_failed_jobs"] == "1"
    assert "classifier.n_neighbors=500" in parents[0].data.tags["sensorbot.failed_jobs"]


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (["experiment=no_such_experiment"], "experiment=no_such_experiment: no option 'no_such_experiment' in config"),
        (["classifier=no_such_option"], "classifier=no_such_option: no option 'no_such_option' in config group"),
        (["hydra/launcher=ray"], "hydra/launcher=ray: no option 'ray' in config group 'hydra/launcher'"),
        (
            ["classifier.name=ldaa"],
            "classifier.name (in command line: classifier.name=ldaa): unknown classifier component 'ldaa'. Did you "
            "mean 'lda'",
        ),
        (["+classifier.shrinkage_typo=1"], "has no parameter 'shrinkage_typo'"),
        (["classifier.solver=5"], "classifier.solver (in command line: classifier.solver=5): 5 is not a valid"),
        (["tracking.root=/proc/sensorbot-not-writable"], "tracking.root: cannot create the tracking folder"),
        (["dataset.path=/nonexistent/rampp"], "/nonexistent/rampp"),
        (["task.step=-1.0"], "task.step (in command line: task.step=-1.0): -1.0 is not a valid float > 0, cm⁻¹"),
        (
            ["classifier=knn", "classifier.n_neighbors=500"],
            "experiment raman_baseline failed: ValueError: Expected n_neighbors <= n_samples_fit",
        ),
        (["tracking.uri=http://127.0.0.1:9"], "cannot reach the MLflow tracking server at http://127.0.0.1:9"),
        (["experiment=raman_classify"], "task.model (in conf/experiment/raman_classify.yaml): no value given"),
        (["experiment=guidance_replay"], "set exactly one of task.session=<the session/ folder"),
        (
            ["experiment=point_contact_demo", "robot=puma560"],
            "set robot=point_contact_robot (robot=puma560 was chosen)",
        ),
    ],
)
def test_bad_input_is_one_clear_error_and_leaves_the_store_intact(
    store_with_a_run: Path, overrides: list[str], expected: str
) -> None:
    uri = store_uri(store_with_a_run)
    before = [(r.info.run_id, r.info.status, dict(r.data.metrics)) for r in store_runs(uri)]
    assert before and before[0][1] == "FINISHED"

    result = run_app(store_with_a_run, *overrides)
    assert result.returncode != 0
    assert expected in result.output
    assert "Traceback" not in result.output
    after = [(r.info.run_id, r.info.status, dict(r.data.metrics)) for r in store_runs(uri)]
    assert after[: len(before)] == before
    assert all(status != "RUNNING" for _, status, _ in after)
