"""A Hydra multirun as one MLflow parent run with one nested child run per job (DESIGN §4).

Hydra runs ``on_multirun_start`` in the launching process and ``on_job_start``/``on_job_end`` in the
process that runs the job (the same one for the basic launcher, a worker for joblib). The parent's
id therefore travels through a small JSON file in the sweep directory. Hydra turns exceptions raised
inside callbacks into warnings, so nothing here relies on raising: a callback that fails records the
failure, the job then refuses to run untracked (it raises :class:`TrackingError` itself), and the
launching process closes the parent from the store's view of its children in :func:`finish_sweep`.
"""

from __future__ import annotations

import json
import logging
import uuid
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from sensorbot.tracking.lifecycle import close_stale_runs, install_signal_handlers, termination_reason
from sensorbot.tracking.run import Tracker, retry_on_concurrent_write
from sensorbot.tracking.store import (
    DEFAULT_RETRIES,
    DEFAULT_TIMEOUT_S,
    TrackingError,
    TrackingSettings,
    resolve_tracking,
)

log = logging.getLogger(__name__)

SWEEP_FILE = ".sensorbot_sweep.json"
SWEEP_TAG = "sensorbot.sweep_id"
OVERRIDES_TAG = "sensorbot.overrides"
PLANNED_TAG = "sensorbot.planned_jobs"
JOBS_TAG = "sensorbot.jobs"
NOT_RUN = "NOT_RUN"

_prepared_child: Tracker | None = None
_prepared_error: str | None = None
_open_parent: dict[str, str] | None = None


def experiment_name(config: DictConfig) -> str | None:
    """The MLflow experiment of a run or sweep: the experiment file chosen, else the task's name.

    ``tracking.experiment`` overrides both (see :func:`resolve_tracking`). Every job of a sweep logs
    into its parent's experiment, so a sweep never spreads over several experiments.
    """
    from hydra.core.hydra_config import HydraConfig

    hydra_node = config.get("hydra") if "hydra" in config else None
    if hydra_node is None and HydraConfig.initialized():
        hydra_node = HydraConfig.get()  # the task function's config has no hydra node
    chosen = hydra_node.runtime.choices.get("experiment") if hydra_node is not None else None
    task = config.get("task") or {}
    return str(chosen) if chosen else task.get("name")


def tracking_settings(config: DictConfig, cwd: str) -> TrackingSettings:
    """Tracking settings of a composed config; relative paths are taken from ``cwd`` (launch folder)."""
    tracking = OmegaConf.to_container(config.get("tracking") or OmegaConf.create({}), resolve=True)
    return resolve_tracking(tracking, Path(cwd), experiment_name(config))


def planned_jobs(config: DictConfig) -> list[str] | None:
    """The overrides of every job a basic sweeper will launch; for a sweeper that chooses as it goes
    (Optuna) one placeholder per trial of ``n_trials``; ``None`` where the sweep cannot be expanded here."""
    if not str(config.hydra.sweeper.get("_target_", "")).endswith("BasicSweeper"):
        n_trials = config.hydra.sweeper.get("n_trials")
        return [f"trial {i} (chosen by the sweeper)" for i in range(n_trials)] if isinstance(n_trials, int) else None
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = [f"{k}={v}" for k, v in (config.hydra.sweeper.get("params") or {}).items()] + job_overrides(config)
    try:
        batches = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)
    except Exception:  # noqa: BLE001 - e.g. glob() needs the config loader; the children are listed anyway
        return None
    return [" ".join(job) for batch in batches for job in batch]


def _sweep_file(config: DictConfig) -> Path:
    return Path(config.hydra.sweep.dir) / SWEEP_FILE


def is_multirun(config: DictConfig) -> bool:
    from hydra.types import RunMode

    return config.hydra.mode == RunMode.MULTIRUN


def job_overrides(config: DictConfig) -> list[str]:
    return [str(o) for o in OmegaConf.to_container(config.hydra.overrides.task)]


def run_name(overrides: list[str]) -> str:
    """A readable run name: the overrides that change the experiment (store location left out)."""
    return " ".join(o for o in overrides if not o.lstrip("+~").startswith(("tracking.", "hydra.")))


def close_stale(uri: str) -> None:
    """Close the runs left RUNNING in the store at ``uri`` by processes that are gone; a warning if it cannot."""
    try:
        close_stale_runs(uri)
    except Exception as exc:  # noqa: BLE001 - the run itself reports an unusable store
        log.warning("sensorbot: could not check the store for runs left RUNNING: %s", exc)


class MlflowSweepCallback(Callback):
    """Creates the sweep's parent run, a child run per job, and closes both with the right status."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        # The store's stale runs are closed by the run itself once its config has passed the checks
        # (run_experiment): a config that fails them exits before MLflow is imported.
        install_signal_handlers()

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        global _open_parent
        install_signal_handlers()
        state: dict[str, Any] = {"sweep_id": uuid.uuid4().hex[:12]}
        try:
            settings = tracking_settings(config, config.hydra.runtime.cwd)
            close_stale(settings.uri)
            planned = planned_jobs(config)
            parent = Tracker.start(
                settings,
                run_name=f"sweep {settings.experiment} {state['sweep_id']}",
                tags={
                    SWEEP_TAG: state["sweep_id"],
                    "sensorbot.role": "sweep_parent",
                    OVERRIDES_TAG: " ".join(job_overrides(config)),
                    **({PLANNED_TAG: json.dumps(planned)[:5000]} if planned is not None else {}),
                },
            )
            state.update(
                parent_run_id=parent.run_id,
                uri=settings.uri,
                key=settings.key,
                timeout_s=settings.timeout_s,
                retries=settings.retries,
                artifact_root=settings.artifact_root,
                experiment=settings.experiment,
            )
            _open_parent = {k: str(v) for k, v in state.items() if v is not None}
            _open_parent["sweep_dir"] = str(config.hydra.sweep.dir)
            _open_parent["objective"] = str(config.get("objective") or "objective")
            _open_parent["direction"] = str(OmegaConf.select(config, "hydra.sweeper.direction") or "maximize")
        except Exception as exc:  # noqa: BLE001 - recorded; every job then fails loudly
            state["error"] = f"{type(exc).__name__}: {exc}"
            log.error("sensorbot: could not create the sweep's parent MLflow run: %s", state["error"])
        path = _sweep_file(config)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(state))

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        global _prepared_child, _prepared_error
        _prepared_child, _prepared_error = None, None
        if not is_multirun(config):
            return
        install_signal_handlers()
        try:
            state = json.loads(_sweep_file(config).read_text())
            if "error" in state:
                raise TrackingError(f"the sweep has no parent run ({state['error']})")
            settings = TrackingSettings(
                state["uri"], state.get("artifact_root"), state["experiment"], state.get("key", "tracking.uri"),
                float(state.get("timeout_s", DEFAULT_TIMEOUT_S)), int(state.get("retries", DEFAULT_RETRIES)),
            )  # fmt: skip
            settings.apply_waits()
            overrides = job_overrides(config)
            _prepared_child = Tracker.start(
                settings,
                run_name=run_name(overrides) or f"job {config.hydra.job.num}",
                tags={
                    SWEEP_TAG: state["sweep_id"],
                    OVERRIDES_TAG: " ".join(overrides),
                    "sensorbot.job_num": str(config.hydra.job.num),
                    "sensorbot.role": "sweep_child",
                },
                parent_run_id=state["parent_run_id"],
            )
        except Exception as exc:  # noqa: BLE001 - the job raises it (see prepared_child)
            _prepared_error = f"{type(exc).__name__}: {exc}"
            log.error("sensorbot: could not create this job's MLflow run: %s", _prepared_error)

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        global _prepared_child
        child, _prepared_child = _prepared_child, None
        if child is None:
            return
        from hydra.core.utils import JobStatus

        run = child.client.get_run(child.run_id)
        if run.info.status == "RUNNING":
            failed = job_return.status != JobStatus.COMPLETED
            error = job_return._return_value if failed and isinstance(job_return._return_value, BaseException) else None
            child.end("FAILED" if failed else "FINISHED", error=error)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        finish_sweep()


def prepared_child() -> Tracker:
    """The child run that ``on_job_start`` created for this job; raises if there is none."""
    if _prepared_child is None:
        raise TrackingError(f"sweep job has no MLflow child run: {_prepared_error or 'the sweep callback did not run'}")
    return _prepared_child


@retry_on_concurrent_write
def finish_sweep() -> None:
    """Close the open parent run with every job's final state (see :func:`record_jobs`).

    KILLED when this process is being stopped by a signal, FAILED if any job did not finish (failed,
    killed or never run), else FINISHED.
    """
    global _open_parent
    state = _open_parent
    if state is None:
        return
    from mlflow import MlflowClient

    client = MlflowClient(state["uri"])
    parent = client.get_run(state["parent_run_id"])
    killed = termination_reason()
    if killed is not None:
        client.set_tag(parent.info.run_id, "sensorbot.killed", killed)
    failed = record_jobs(client, parent, killed=killed)
    children = client.search_runs(
        [parent.info.experiment_id],
        filter_string=f"tags.mlflow.parentRunId = '{parent.info.run_id}'",
        max_results=50000,
    )
    log_objective_summary(client, parent.info.run_id, children, state["objective"], state.get("direction", "maximize"))
    log_best_trial(client, parent.info.run_id, Path(state["sweep_dir"]), state["objective"])
    client.set_terminated(parent.info.run_id, status="KILLED" if killed else "FAILED" if failed else "FINISHED")
    _open_parent = None  # only now: a retry after a locked store must find the parent still open


def record_jobs(client: Any, parent: Any, killed: str | None) -> int:
    """Write every job's final state onto the sweep's parent run; returns how many did not finish.

    Children still RUNNING are ended: KILLED with ``killed`` (why the sweep was stopped) as their
    ``sensorbot.killed``, or FAILED when the sweep was not stopped (their process ended without
    closing them). Jobs the sweeper planned (``sensorbot.planned_jobs``) but never
    started are listed as NOT_RUN. Tags ``sensorbot.jobs`` (``num state`` per job),
    ``sensorbot.n_jobs``, ``sensorbot.n_failed_jobs``, ``sensorbot.failed_jobs`` (their overrides) and
    the artifact ``jobs.json`` (num, overrides, state, run id of each job).
    """
    import tempfile

    from sensorbot.tracking.lifecycle import KILLED_TAG

    children = client.search_runs(
        [parent.info.experiment_id],
        filter_string=f"tags.mlflow.parentRunId = '{parent.info.run_id}'",
        max_results=50000,
    )
    jobs: dict[int, dict[str, Any]] = {}
    for child in children:
        status = child.info.status
        if status == "RUNNING":
            status = "KILLED" if killed else "FAILED"
            client.set_tag(child.info.run_id, KILLED_TAG, killed or "the job's process ended without closing its run")
            client.set_terminated(child.info.run_id, status=status)
        num = child.data.tags.get("sensorbot.job_num", "")
        key = int(num) if num.isdigit() else 10**9 + len(jobs)
        jobs[key] = {
            "num": key, "overrides": child.data.tags.get(OVERRIDES_TAG, ""), "state": status,
            "run_id": child.info.run_id,
        }  # fmt: skip
    planned = json.loads(parent.data.tags[PLANNED_TAG]) if PLANNED_TAG in parent.data.tags else []
    for num, overrides in enumerate(planned):
        jobs.setdefault(num, {"num": num, "overrides": overrides, "state": NOT_RUN, "run_id": None})
    listing = [jobs[k] for k in sorted(jobs)]
    failed = [j for j in listing if j["state"] != "FINISHED"]
    run_id = parent.info.run_id
    client.set_tag(run_id, JOBS_TAG, "; ".join(f"{j['num']} {j['state']}" for j in listing)[:5000])
    client.set_tag(run_id, "sensorbot.n_jobs", str(len(listing)))
    client.set_tag(run_id, "sensorbot.n_failed_jobs", str(len(failed)))
    if failed:
        names = "; ".join(f"{j['overrides'] or j['run_id']} ({j['state']})" for j in failed)
        client.set_tag(run_id, "sensorbot.failed_jobs", names[:5000])
        log.error("sensorbot: %d of %d sweep jobs did not finish: %s", len(failed), len(listing), names)
    with tempfile.TemporaryDirectory(prefix="sensorbot-jobs-") as tmp:
        path = Path(tmp) / "jobs.json"
        path.write_text(json.dumps(listing, indent=1))
        client.log_artifact(run_id, str(path))
    return len(failed)


@retry_on_concurrent_write
def fail_orphaned_child(job_num: int, reason: str) -> None:
    """End as FAILED (with ``sensorbot.error``) the child run of job ``job_num`` whose process died."""
    state = _open_parent
    if state is None:
        return
    from mlflow import MlflowClient

    from sensorbot.tracking.lifecycle import ERROR_TAG

    client = MlflowClient(state["uri"])
    parent = client.get_run(state["parent_run_id"])
    children = client.search_runs(
        [parent.info.experiment_id],
        filter_string=f"tags.mlflow.parentRunId = '{parent.info.run_id}' and tags.`sensorbot.job_num` = '{job_num}'",
    )
    for child in children:
        if child.info.status == "RUNNING":
            client.set_tag(child.info.run_id, ERROR_TAG, reason[:5000])
            client.set_terminated(child.info.run_id, status="FAILED")


def log_objective_summary(client: Any, run_id: str, children: list[Any], objective: str, direction: str) -> None:
    """Best, mean, min and max of the objective metric over the sweep's finished children, on the parent.

    "Best" follows the sweeper's ``direction`` (``minimize`` or ``maximize``, the default); the child that
    gave it is tagged ``sensorbot.best_run_id``.
    """
    finished = [c for c in children if c.info.status == "FINISHED"]
    scored = [(c.data.metrics[objective], c) for c in finished if objective in c.data.metrics]
    if not scored:
        return
    values = [v for v, _ in scored]
    pick = min if str(direction).lower().startswith("min") else max
    best_value, best_child = pick(scored, key=lambda item: item[0])
    for name, value in (("best", best_value), ("mean", sum(values) / len(values)), ("min", min(values)),
                        ("max", max(values))):  # fmt: skip
        client.log_metric(run_id, f"sweep_{name}_{objective}", float(value))
    client.set_tag(run_id, "sensorbot.best_run_id", best_child.info.run_id)


def log_best_trial(client: Any, run_id: str, sweep_dir: Path, objective: str) -> None:
    """Copy an optimising sweeper's result (``optimization_results.yaml``) onto the parent run."""
    results = sweep_dir / "optimization_results.yaml"
    if not results.exists():
        return
    found = OmegaConf.to_container(OmegaConf.load(results))
    for key, value in (found.get("best_params") or {}).items():
        client.log_param(run_id, f"best.{key}", value)
    if isinstance(found.get("best_value"), int | float):
        client.log_metric(run_id, f"best_{objective}", float(found["best_value"]))
    client.log_artifact(run_id, str(results))
