"""The whole config is checked before anything runs: typos are one-line errors and leave no run."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from sensorbot.paths import CONF_DIR
from sensorbot.precheck import compose, sources_of, sweep_jobs, without_hydra
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.validation import BASE_KEYS, TRACKING_KEYS, check_config, experiment_nodes
from tests.conftest import REPO, SHARED_DATA, run_app, store_runs

EXPERIMENT_FILES = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


def test_the_registry_index_matches_the_code() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.registry.index", "--check"], capture_output=True, text=True, cwd=REPO
    )
    assert proc.returncode == 0, proc.stderr


def test_the_tracking_schema_is_the_default_tracking_file() -> None:
    assert set(OmegaConf.load(CONF_DIR / "tracking" / "default.yaml")) == TRACKING_KEYS
    assert set(OmegaConf.load(CONF_DIR / "config.yaml")) - {"defaults"} <= BASE_KEYS


@pytest.mark.parametrize("experiment", EXPERIMENT_FILES)
def test_every_declared_task_parameter_is_in_the_composed_config_so_no_override_needs_a_plus(experiment: str) -> None:
    cfg = compose([f"experiment={experiment}"])
    params = [p.name for p in EXPERIMENT.parameters(str(cfg.task.name))]
    absent = [k for k in params if k not in cfg.task and not OmegaConf.is_missing(cfg.task, k)]
    assert not absent, f"experiment={experiment}: the composed task has no keys {absent}"


def restated(node: dict, kind: str, name: str) -> list[str]:
    """The keys of ``node`` whose value is the declared default of component ``kind/name``."""
    from sensorbot.declared_defaults import declared_defaults

    def plain(value):
        return [plain(v) for v in value] if isinstance(value, list | tuple) else value

    defaults = {k: plain(v) for k, v in declared_defaults(kind, name).items() if v != "???"}
    return [
        k for k, v in node.items()
        if k in defaults and plain(v) == defaults[k] and isinstance(v, bool) == isinstance(defaults[k], bool)
    ]  # fmt: skip


@pytest.mark.parametrize("experiment", EXPERIMENT_FILES)
def test_experiment_files_state_only_what_differs_from_the_declared_defaults(experiment: str) -> None:
    raw = OmegaConf.load(CONF_DIR / "experiment" / f"{experiment}.yaml")
    task = OmegaConf.to_container(raw.get("task") or OmegaConf.create({}))
    if "name" not in task:
        assert any(isinstance(d, str) and d in EXPERIMENT_FILES for d in raw.defaults), experiment
        name = str(compose([f"experiment={experiment}"]).task.name)
    else:
        name = task["name"]
        start = f"/declared/experiment/{name}@task"
        assert start in raw.defaults, f"{experiment}.yaml does not start from its declared defaults ({start})"
    keys = restated(task, "experiment", name)
    assert not keys, f"conf/experiment/{experiment}.yaml restates the declared defaults of task keys {keys}"


# config groups named like the registry kind of their options
GROUPS = ("classifier", "dataset", "feature", "evaluator", "calibration", "registration", "device", "analysis")
GROUP_OPTIONS = sorted(p for group in GROUPS for p in (CONF_DIR / group).glob("*.yaml"))


@pytest.mark.parametrize("path", GROUP_OPTIONS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_group_files_state_only_what_differs_from_the_declared_defaults(path: Path) -> None:
    from sensorbot.declared_defaults import declared_defaults

    node = OmegaConf.to_container(OmegaConf.load(path))
    kind = path.parent.name
    keys = restated(node, kind, node["name"])
    assert not keys, f"{path.parent.name}/{path.name} restates the declared defaults of {keys}"
    if len(node) > 2 or set(declared_defaults(kind, node["name"])) - set(node):
        assert f"/declared/{kind}/{node['name']}@_here_" in node.get("defaults", []), path


@pytest.mark.parametrize("path", sorted((CONF_DIR / "preprocess").glob("*.yaml")), ids=lambda p: p.stem)
def test_pipeline_steps_state_only_what_differs_from_the_declared_defaults(path: Path) -> None:
    keys = []
    for number, step in enumerate(OmegaConf.to_container(OmegaConf.load(path)).get("steps") or []):
        keys += [f"steps.{number}.{k}" for k in restated(step, "preprocess", step["name"])]
    assert not keys, f"preprocess/{path.name} restates the declared defaults of {keys}"


def test_a_plus_written_for_a_key_the_file_did_not_list_still_sets_it() -> None:
    from sensorbot.precheck import plus_sets

    assert plus_sets(["+task.fixed_points=3", "+classifer=knn", "+hydra.job.chdir=true", "++a.b=1"]) == [
        "++task.fixed_points=3", "+classifer=knn", "+hydra.job.chdir=true", "++a.b=1",
    ]  # fmt: skip
    check = [sys.executable, "-m", "sensorbot.cli.check"]
    single = [*check, "experiment=calibration_noisy", "+task.fixed_points=3"]
    proc = subprocess.run(single, capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    sweep = [*check, "-m", "experiment=calibration_noisy", "+task.fixed_points=3,4"]
    proc = subprocess.run(sweep, capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0 and "2 jobs" in proc.stdout, proc.stderr


def test_a_task_key_the_file_does_not_list_is_set_and_checked_from_the_command_line() -> None:
    assert "move_s" not in OmegaConf.load(CONF_DIR / "experiment" / "guidance_session.yaml").task
    cfg = compose(["experiment=guidance_session", "task.move_s=0.3"])
    assert cfg.task.move_s == 0.3 and cfg.task.rest_s == 0.5
    check = [sys.executable, "-m", "sensorbot.cli.check", "experiment=guidance_session"]
    assert subprocess.run([*check, "task.move_s=0.3"], capture_output=True, cwd=REPO).returncode == 0
    bad = subprocess.run([*check, "task.move_s=-1"], capture_output=True, text=True, cwd=REPO)
    assert bad.returncode == 1
    assert "task.move_s (in command line: task.move_s=-1): -1" in bad.stderr and "> 0" in bad.stderr


@pytest.mark.parametrize("experiment", EXPERIMENT_FILES)
def test_every_experiment_default_config_passes_the_check_or_names_the_missing_value(experiment: str) -> None:
    cfg = compose([f"experiment={experiment}"])
    missing = [f"task.{k}" for k in cfg.task if OmegaConf.is_missing(cfg.task, k)]
    if missing:
        with pytest.raises(ConfigError, match=rf"{missing[0]} .*no value given"):
            check_config(without_hydra(cfg), sources_of(cfg))
        return
    try:
        assert check_config(without_hydra(cfg), sources_of(cfg)) == cfg.task.name
    except ConfigError as exc:
        if "shared/data" in str(exc) and not SHARED_DATA.is_dir() and not os.environ.get("CI"):
            pytest.skip(f"{SHARED_DATA} absent (allowed outside CI only)")
        raise


def test_experiments_declare_only_known_node_kinds() -> None:
    kinds = {"dataset", "feature", "classifier", "evaluator", "analysis", "robot_model", "calibration",
             "registration", "device", "pipeline", "plots", "config"}  # fmt: skip
    for name in EXPERIMENT.names():
        assert set(experiment_nodes(name).values()) <= kinds, name


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (["classifier.solver=bogus"], r"^classifier\.solver \(in command line: classifier\.solver=bogus\): 'bogus' "),
        (["classifier=ldaa"], r"^classifier=ldaa: no option 'ldaa' in config group 'classifier'\. Did you mean 'lda'"),
        (["+classifer=knn"], r"^classifer: .*uses no config node 'classifer'\. Did you mean 'classifier'\?"),
        (["+tracking.url=http://x"], r"^tracking\.url: no such tracking setting\. Did you mean 'uri'\?"),
        (["seed=abc"], r"^seed \(in command line: seed=abc\): 'abc' is not an integer"),
        (["dataset.path=/no/such/folder"], r"^dataset\.path .*'/no/such/folder' does not exist"),
        (["experiment=calibration_noisy", "task.fixed_pointz=3"], r"has no key 'fixed_pointz'\. Did you mean "),
        (["experiment=raman_evaluate", "preprocess=snv", "preprocess.steps.0.name=snvv"], r"Did you mean 'snv'"),
        (["experiment=calibration_real_loo", "robot=file"], r"^robot\.path .*no value given \(\?\?\?\)"),
        (
            ["experiment=raman_evaluate_mouse_colon", "task.relabel={Hp: normal}"],
            r"^task\.relabel: the value given is merged into \{'Normal': .*raman_evaluate_mouse_colon\.yaml\) has no "
            r"key 'Hp'; to replace the dict, give '~task\.relabel' '\+task\.relabel=\.\.\.'",
        ),
    ],
)
def test_sensorbot_check_reports_each_mistake_in_one_line(overrides: list[str], expected: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.cli.check", *overrides], capture_output=True, text=True, cwd=REPO
    )
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.search(expected, lines[0].removeprefix("sensorbot-check: error: ")), lines[0]


@pytest.mark.parametrize("experiment", EXPERIMENT_FILES)
def test_no_task_key_defaults_to_an_empty_dict(experiment: str) -> None:
    """An empty dict in struct mode refuses every key a ``task.key={...}`` override merges into it."""
    cfg = compose([f"experiment={experiment}"])
    given = [k for k in cfg.task if not OmegaConf.is_missing(cfg.task, k)]
    empty = [k for k in given if OmegaConf.is_dict(cfg.task[k]) and len(cfg.task[k]) == 0]
    assert not empty, f"conf/experiment/{experiment}.yaml: task keys {empty} default to {{}}; give null instead"


def test_metadata_filters_and_relabels_are_given_without_plus() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.cli.check", "experiment=raman_evaluate", "task.select={water: [FW, ref]}",
         r"task.relabel={PS \(film\): PS}"],
        capture_output=True, text=True, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_an_unknown_key_with_hydras_cfg_flag_still_gets_the_close_matches() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.app", "experiment=raman_evaluate", "task.selct=1", "--cfg", "job"],
        capture_output=True, text=True, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 1
    assert "task.selct: task (in conf/experiment/raman_evaluate.yaml) has no key 'selct'. Did you mean 'select'" in (
        proc.stderr
    )


def test_sensorbot_check_accepts_a_valid_sweep_and_counts_its_jobs() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sensorbot.cli.check", "-m", "classifier=lda,knn", "seed=1,2"],
        capture_output=True, text=True, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "4 jobs checked" in proc.stdout


def test_sweep_jobs_expands_like_the_basic_sweeper() -> None:
    assert sweep_jobs(["a=1,2", "b=x"]) == [["a=1", "b=x"], ["a=2", "b=x"]]
    assert sweep_jobs(["c=interval(0,1)"]) == [[]]


def _robot_with_a_typo(tmp_path: Path) -> Path:
    good = (CONF_DIR / "robot" / "aesop1000.yaml").read_text()
    bad = tmp_path / "robot.yaml"
    bad.write_text(good.replace("convention: standard", "convention: standrad"))
    return bad


@pytest.mark.parametrize(
    ("case", "overrides", "expected"),
    [
        ("classifier", ["classifier.solver=bogus"], "classifier.solver"),
        ("dataset path", ["experiment=library_import", "dataset.path=/no/such/rampp"], "dataset.path"),
        ("robot YAML", ["experiment=calibration_real_loo", "robot=file"], "robot"),
    ],
)
def test_a_typo_in_a_group_node_exits_1_with_one_line_and_leaves_no_run(
    tmp_path: Path, case: str, overrides: list[str], expected: str
) -> None:
    if case == "robot YAML":
        overrides = [*overrides, f"robot.path={_robot_with_a_typo(tmp_path)}"]
    result = run_app(tmp_path, *overrides)
    assert result.returncode == 1, result.output
    errors = [line for line in result.output.splitlines() if "error" in line.lower()]
    assert len(errors) == 1 and expected in errors[0], result.output
    assert "Traceback" not in result.output
    if case == "robot YAML":
        assert "standrad" in errors[0] and str(tmp_path / "robot.yaml") in errors[0]
    db = tmp_path / "runs" / "mlflow.db"
    assert not db.exists() or store_runs(result.tracking_uri) == []


def test_a_sweep_with_one_invalid_job_runs_nothing_and_names_that_job(tmp_path: Path) -> None:
    result = run_app(tmp_path, "classifier.solver=svd,bogus", "seed=1,2", multirun=True)
    assert result.returncode == 1, result.output
    assert "sweep job 2 of 4 (classifier.solver=bogus seed=1)" in result.output, result.output
    db = tmp_path / "runs" / "mlflow.db"
    assert not db.exists() or store_runs(result.tracking_uri) == []
    assert not list(result.output_dir.glob("*/metrics.json"))


LIGHT = """
import sys
sys.argv = {argv!r}
from {module} import main
try:
    main()
except SystemExit:
    pass
heavy = sorted(m for m in ("torch", "mlflow") if m in sys.modules)
print("HEAVY", heavy)
"""


@pytest.mark.parametrize(
    ("module", "argv"),
    [
        ("sensorbot.app", ["sensorbot", "--help"]),
        ("sensorbot.cli.list_components", ["sensorbot-list"]),
        ("sensorbot.cli.check", ["sensorbot-check", "experiment=guidance_phantom"]),
        ("sensorbot.cli.check", ["sensorbot-check", "classifier=ldaa"]),
    ],
)
def test_help_list_and_check_import_neither_torch_nor_mlflow(module: str, argv: list[str]) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", LIGHT.format(module=module, argv=argv)], capture_output=True, text=True, cwd=REPO
    )
    assert "HEAVY []" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]
