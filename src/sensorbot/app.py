"""The ``sensorbot`` command: the Hydra entry point that runs one experiment (DESIGN §4).

``sensorbot experiment=<name> group=option key=value`` composes ``conf/``, builds the experiment
component named by ``task.name``, runs it inside an MLflow run, writes ``metrics.json`` into the run
directory and prints a one-line summary. ``sensorbot -m ...`` sweeps (see :mod:`sensorbot.tracking.sweep`).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from sensorbot.experiments.base import RunContext, seed_everything
from sensorbot.paths import CONF_DIR
from sensorbot.registry import EXPERIMENT, PREPROCESS, REGISTRIES, ConfigError, build
from sensorbot.tracking import sweep
from sensorbot.tracking.callbacks import limit_hydra_callbacks
from sensorbot.tracking.params import flatten
from sensorbot.tracking.run import Tracker
from sensorbot.tracking.store import TrackingError, write_run_record
from sensorbot.tracking.tags import group_choices, run_tags
from sensorbot.validation import PIPELINE, PLAIN, PLOTS, Sources, check_config

log = logging.getLogger("sensorbot")


class ExperimentFailed(RuntimeError):
    """An experiment raised; carries a one-paragraph message for the command line."""


def _conf_dirs() -> tuple[Path, ...]:
    dirs = []
    for source in HydraConfig.get().runtime.config_sources:
        if source.provider in ("main", "command-line", "sensorbot.conf") and source.schema == "file":
            dirs.append(Path(source.path))
    return tuple(dirs)


def _summary(name: str, metrics: dict[str, float], run_id: str, uri: str) -> str:
    shown = ", ".join(f"{k}={v:.4g}" for k, v in list(metrics.items())[:6])
    return f"sensorbot {name}: {shown} | MLflow run {run_id} in {uri}"


def prebuild(cfg: DictConfig, nodes: dict[str, str], sources: Sources) -> None:
    """Build (and drop) every declared component node once, before the run exists.

    The index-based check covers names, parameters, types and input files; building also runs the
    components' own checks (value ranges, file contents such as a robot YAML). Devices are left out:
    building a driver may open its link.
    """
    for key, kind in nodes.items():
        node = OmegaConf.select(cfg, key)
        if node is None or kind in (PLAIN, "device"):
            continue
        if kind == PIPELINE:
            for i, step in enumerate(node.steps):
                build(PREPROCESS, step, where=f"{key}.steps.{i}", source=sources.of(key))
        elif kind == PLOTS:
            for stem, spec in node.items():
                if spec:
                    build(REGISTRIES["plot"], spec, where=f"{key}.{stem}", source=sources.of(key))
        else:
            build(REGISTRIES[kind], node, where=key, source=sources.of(key))


def run_experiment(cfg: DictConfig) -> dict[str, float]:
    """Check the whole config, then run the configured experiment in a tracked MLflow run."""
    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    choices = group_choices(hydra_cfg.runtime.choices)
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    sources = Sources(choices, _conf_dirs(), tuple(str(o) for o in hydra_cfg.overrides.task))
    name = check_config(cfg, sources)
    if cfg.get("verbose"):
        os.environ["MLFLOW_LOGGING_LEVEL"] = "INFO"
        logging.getLogger("mlflow").setLevel(logging.INFO)
    experiment = build(EXPERIMENT, cfg.task, where="task", source=sources.of("task"))
    nodes = dict(type(experiment).nodes)
    prebuild(cfg, nodes, sources)
    seed_everything(int(cfg.seed))

    resolved = OmegaConf.to_container(cfg, resolve=True)
    if multirun:
        tracker = sweep.prepared_child()
    else:
        overrides = [str(o) for o in hydra_cfg.overrides.task]
        settings = sweep.tracking_settings(cfg, hydra_cfg.runtime.cwd)
        sweep.close_stale(settings.uri)
        tracker = Tracker.start(
            settings,
            run_name=" ".join([str(cfg.task.name), sweep.run_name(overrides)]).strip(),
            tags={sweep.OVERRIDES_TAG: " ".join(overrides)},
        )
    try:
        tracker.set_tags(run_tags(cfg, choices))
        write_run_record(output_dir, tracker.run_id, tracker.settings.uri)
        tracker.log_params(flatten(resolved))
        config_path = output_dir / "resolved_config.yaml"
        config_path.write_text(OmegaConf.to_yaml(cfg, resolve=True))
        tracker.log_artifact(config_path)
        ctx = RunContext(
            cfg=cfg, output_dir=output_dir, choices=choices, tracker=tracker, conf_dirs=sources.conf_dirs, nodes=nodes
        )
        metrics = {k: float(v) for k, v in experiment.run(ctx).items()}
        tracker.log_metrics(metrics)
        metrics_path = output_dir / "metrics.json"
        metrics_path.write_text(json.dumps(metrics, indent=2, sort_keys=True))
        tracker.log_artifact(metrics_path)
    except BaseException as exc:
        tracker.end("FAILED", error=exc)
        raise
    tracker.end("FINISHED")
    log.info(_summary(name, metrics, tracker.run_id, tracker.settings.uri))
    log.info("results in %s; browse runs with: mlflow ui --backend-store-uri %s", output_dir, tracker.settings.uri)
    return metrics


def objective_value(cfg: DictConfig, metrics: dict[str, float]) -> Any:
    """What the job returns to the sweeper: the ``objective`` metric if configured, else all metrics."""
    name = cfg.get("objective")
    if not name:
        return metrics
    if name not in metrics:
        raise ConfigError(f"objective: the run has no metric {name!r}; its metrics: {', '.join(sorted(metrics))}.")
    return metrics[name]


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def _hydra_main(cfg: DictConfig) -> Any:
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    try:
        metrics = run_experiment(cfg)
        return objective_value(cfg, metrics)
    except (ConfigError, TrackingError, FileNotFoundError) as exc:
        message = f"sensorbot: error: {exc}"
        log.error(message)
        if multirun:
            raise ExperimentFailed(message) from exc
        raise SystemExit(1) from exc
    except Exception as exc:
        trace = Path(HydraConfig.get().runtime.output_dir) / "error.txt"
        trace.write_text(traceback.format_exc())
        message = f"sensorbot: experiment {cfg.get('task', {}).get('name')} failed: {type(exc).__name__}: {exc}"
        log.error("%s (traceback in %s)", message, trace)
        if multirun:
            raise
        raise SystemExit(1) from exc


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: checks a sweep's jobs first, reports Hydra's errors in one line, and
    closes a sweep's parent run however the sweep ended."""
    from sensorbot.precheck import plus_sets

    argv = plus_sets(sys.argv[1:] if argv is None else argv)
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"
    # MLflow's own INFO lines ("Creating initial MLflow database tables", download bars) stay out of the
    # one-line summary; `verbose=true` brings them back.
    os.environ.setdefault("MLFLOW_LOGGING_LEVEL", "WARNING")
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    limit_hydra_callbacks()
    try:
        args = hydra_args(argv)
        if args.multirun and not (args.help or args.hydra_help or args.cfg or args.info or args.config_dir):
            from sensorbot.precheck import check_overrides

            jobs = check_overrides(args.overrides, multirun=True)
            log.debug("checked the configs of %d sweep jobs", jobs)
        # Hydra re-raises instead of printing its report, so that the report is one line (below).
        os.environ["HYDRA_FULL_ERROR"] = "1"
        sys.argv = [sys.argv[0], *argv]
        _hydra_main()
    except ConfigError as exc:
        print(f"sensorbot: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except (HydraException, OmegaConfBaseException, ExperimentFailed) as exc:
        if full_error:
            raise
        from sensorbot.precheck import hydra_message

        message = str(exc) if isinstance(exc, ExperimentFailed) else f"sensorbot: error: {hydra_message(exc, argv)}"
        print(message, file=sys.stderr)
        raise SystemExit(1) from None
    except Exception as exc:
        # A sweep job that raised: its run is FAILED and its traceback is in the job's error.txt.
        if full_error:
            raise
        print(f"sensorbot: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    finally:
        try:
            sweep.finish_sweep()
        except Exception as exc:  # noqa: BLE001 - report, then keep the original exit status
            print(f"sensorbot: error: could not close the sweep's MLflow parent run: {exc}", file=sys.stderr)
            raise SystemExit(1) from exc


def hydra_args(argv: list[str]) -> Any:
    """Hydra's own reading of the command line (overrides, ``-m``, ``--help``, ...)."""
    from hydra._internal.utils import get_args_parser

    return get_args_parser().parse_args(argv)


if __name__ == "__main__":
    # Run the importable module's main, so that process pools pickle its functions by reference.
    from sensorbot import app

    app.main()
