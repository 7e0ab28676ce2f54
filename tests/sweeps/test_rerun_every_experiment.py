"""Every experiment of the README's table re-runs from its MLflow run alone with ``sensorbot-rerun``.

One run of each (its smallest sensible config) is logged to a store that is neither the default nor named
on the re-run's command line: the bare ``sensorbot-rerun <run id>`` must find the store from the run's
own record, re-compose the run (group choices included) and match every metric but durations and rates.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from sensorbot.paths import CONF_DIR
from tests.conftest import REPO, store_runs
from tests.sweeps.test_metric_units import unit_problems

pytestmark = pytest.mark.slow

TARGETS = "task.plan={kind: targets, targets_mm: [[-25,-20,0],[25,-20,0],[0,0,0]]}"
# experiment -> overrides of its smallest sensible run; {name} is the run id of that earlier experiment.
EXPERIMENTS: dict[str, list[str]] = {
    "library_import": ["task.url={root}/library.db"],
    "library_query": ["dataset.url={root}/library.db", "task.export=none"],
    "instrument_calibration": ["task.store={root}/calibrations", "dataset.instruments=[ICV_BW785]"],
    "groups_setops": [],
    "preprocess_only": ["dataset=rampp", "preprocess=default"],
    "background_benchmark": [
        "task.spectra_per_ratio=2",
        "task.real_data=false",
        "task.methods=[adaptive_minmax,imodpoly]",
    ],
    "raman_baseline": [],
    "raman_loo": [],
    "raman_evaluate": [],
    "raman_evaluate_rampp": [],
    "raman_evaluate_ramanchada2": [],
    # three grouped folds instead of one per mouse: the same data, relabelling and grouping, a third of the fits
    "raman_evaluate_mouse_colon": ["evaluator.name=group_kfold", "+evaluator.n_splits=3"],
    "raman_nested_mouse_colon": [
        "evaluator.outer.name=group_kfold",
        "+evaluator.outer.n_splits=3",
        "evaluator.search=optuna",
        "evaluator.n_trials=1",
        "evaluator.report_non_nested=false",
    ],
    "raman_train": [],
    "raman_classify": ["task.model={raman_train}"],
    "tune_raman_svm": ["hydra.sweeper.n_trials=1"],
    "raman_peaks": ["task.select={label: [PS, PE]}"],
    "raman_discriminate": [],
    # the peak fits are raman_peaks' (above); here the other figures
    "raman_plots": ["plot.fitted_peaks=null", "plot.peak_lookup=null"],
    "calibration_ideal": ["robot=stanford_arm", "registration=umeyama", "task.n_evaluation_configurations=100"],
    "calibration_noisy": ["robot=puma560", "registration=umeyama", "task.n_evaluation_configurations=100"],
    "calibration_real": [],
    "calibration_real_loo": [],
    "point_contact_demo": [],
    "guidance_phantom": ["task.igtl_port=0", TARGETS],
    "guidance_session": ["task.igtl_port=0"],
    "guidance_replay": ["task.run_id={guidance_phantom}"],
}
MULTIRUN = {"tune_raman_svm"}
# experiment -> the one whose output (not run id) it reads
READS = {"library_query": "library_import"}


def readme_experiments() -> set[str]:
    """The experiment names in the README's table (``raman_evaluate`` (+ ``_rampp``) expands the suffixes)."""
    text = (REPO / "README.md").read_text()
    table = text.split("### The experiments", 1)[1].split("\n\n", 2)[1]
    names: set[str] = set()
    for row in table.splitlines()[2:]:
        last = None
        for token in re.findall(r"`([^`]+)`", row.split("|")[2]):
            if token.startswith("_") and last is not None:
                names.add(last + token)
            elif (CONF_DIR / "experiment" / f"{token}.yaml").is_file():
                names.add(token)
                last = token
    return names


def test_the_table_is_covered() -> None:
    assert readme_experiments() == set(EXPERIMENTS)


def _run(root: Path, name: str, overrides: list[str], ids: dict[str, str]) -> str:
    """Run ``name`` with its store at ``root/store`` and its run folder below ``root/runs``; its run id."""
    store = f"sqlite:///{root / 'store' / 'mlflow.db'}"
    folder = root / "runs" / ("multirun" if name in MULTIRUN else "hydra") / name
    args = []
    for override in overrides:  # not str.format: overrides hold YAML braces ({label: [PS, PE]})
        for key, value in {"root": str(root), **ids}.items():
            override = override.replace("{" + key + "}", value)
        args.append(override)
    command = [sys.executable, "-m", "sensorbot.app", *(["-m"] if name in MULTIRUN else []), f"experiment={name}"]
    command += [*args, f"tracking.uri={store}", f"hydra.run.dir={folder}", f"hydra.sweep.dir={folder}"]
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    proc = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, f"{name}: {(proc.stdout + proc.stderr)[-3000:]}"
    record = next(folder.rglob("mlflow_run.json"))  # a sweep: its first (only) trial's folder
    return json.loads(record.read_text())["run_id"]


def _run_and_rerun(root: Path, name: str, ids: dict[str, str]) -> tuple[int, str]:
    ids[name] = _run(root, name, EXPERIMENTS[name], ids)
    # No --tracking-uri: the re-run finds the store from the run folder's record under ./runs.
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.cli.rerun", ids[name]],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    return proc.returncode, proc.stdout + proc.stderr[-2000:]


def chains() -> list[list[str]]:
    """The experiments in independent chains: one that names an earlier run id ({name}) or reads its output
    follows it."""
    found: dict[str, list[str]] = {}
    for name, overrides in EXPERIMENTS.items():
        needs = [n for n in EXPERIMENTS if any("{" + n + "}" in o for o in overrides)] + [READS.get(name, name)]
        found.setdefault(needs[0], []).append(name)
    return list(found.values())


@dataclass
class EveryRun:
    """What the runs of every experiment left: the shared store, run ids, re-run results, stray files."""

    store: str
    ids: dict[str, str]
    results: dict[str, tuple[int, str]]
    strays_existed: list[bool]
    strays_exist: list[bool]


@pytest.fixture(scope="module")
def every_run(tmp_path_factory: pytest.TempPathFactory) -> EveryRun:
    """Every experiment run and re-run once for this file's tests: independent chains three at a time,
    each experiment against the one shared store."""
    root = tmp_path_factory.mktemp("every_experiment")
    # What MLflow's own defaults would create in the launch folder: a store and an artifact folder.
    strays = [REPO / "mlflow.db", REPO / "mlruns", root / "mlflow.db", root / "mlruns"]
    existed = [p.exists() for p in strays]
    ids: dict[str, str] = {}

    def chain(names: list[str]) -> dict[str, tuple[int, str]]:
        return {name: _run_and_rerun(root, name, ids) for name in names}

    with ThreadPoolExecutor(max_workers=3) as pool:
        results = {k: v for done in pool.map(chain, chains()) for k, v in done.items()}
    store = f"sqlite:///{root / 'store' / 'mlflow.db'}"
    return EveryRun(store, ids, results, existed, [p.exists() for p in strays])


def test_every_experiment_reruns_with_matching_metrics(every_run: EveryRun) -> None:
    results, ids = every_run.results, every_run.ids
    assert set(results) == set(EXPERIMENTS)
    failed = {name: out for name, (code, out) in results.items() if code != 0}
    assert not failed, "\n\n".join(f"{name}:\n{out}" for name, out in failed.items())
    assert all(f"reproduces {ids[name]}" in out for name, (_, out) in results.items())
    assert every_run.strays_exist == every_run.strays_existed


def test_every_logged_metric_names_its_unit(every_run: EveryRun) -> None:
    """Over the runs above (originals, re-runs, a sweep's parent and child): durations end in ``_s``, rates in
    ``_per_s``, and no unit has two spellings (the rule: ``test_metric_units.unit_problems``)."""
    runs = store_runs(every_run.store)
    logged = {run.data.tags.get("mlflow.runName", run.info.run_id): set(run.data.metrics) for run in runs}
    names = set().union(*logged.values())
    assert len(runs) >= len(EXPERIMENTS) and names, f"the store holds {len(runs)} runs, {len(names)} metric names"
    problems = unit_problems(names)
    assert not problems, "\n".join(problems)
