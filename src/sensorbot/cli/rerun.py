"""``sensorbot-rerun <run>``: re-run an MLflow run from its logged config and compare the results.

``<run>`` is a run id or a run directory (``runs/hydra/<date>/<time>``). The store is the one the run
was logged to: ``--tracking-uri`` when given, else the run directory's ``mlflow_run.json`` record
(searched below ``./runs`` for a bare id), else ``MLFLOW_TRACKING_URI``, else the embedded store
``./runs/mlflow.db``. The run's ``resolved_config.yaml`` artifact becomes the primary config of a new
run in the same store (tagged ``sensorbot.rerun_of``), composed with the original's config-group
choices (tag ``sensorbot.choices``). The new run's dataset content hashes must equal the original's,
and its metrics must match within a relative tolerance; durations and rates (:data:`TIMING_SUFFIXES`)
are reported but not compared. Exit status 0 only if everything matches.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any
from unittest import mock

from sensorbot.tracking.store import find_run_record, read_run_record
from sensorbot.tracking.tags import CHOICES_TAG, RERUN_CHOICES_ENV, RERUN_OF_ENV

# Metric units whose values depend on the machine's speed: durations, rates, and counts of samples taken
# from a real-time stream (``_realtime``: their number is a rate times a duration). Metric names carry
# their unit as a suffix (DESIGN §4), so this is the one place that says which metrics are timings.
TIMING_SUFFIXES = ("_s", "_ms", "_us", "_hz", "_per_s", "_realtime")


def is_timing(name: str) -> bool:
    """Whether metric ``name`` is a duration or a rate (by its unit suffix)."""
    return name.endswith(TIMING_SUFFIXES)


def _same(a: float, b: float, rel_tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return math.isclose(a, b, rel_tol=rel_tol, abs_tol=1e-12)


def compare(original: dict[str, float], new: dict[str, float], rel_tol: float) -> list[str]:
    """Differences between two metric dicts, as lines; timing metrics are skipped; NaN equals NaN."""
    problems = []
    for name, value in sorted(original.items()):
        if is_timing(name):
            continue
        if name not in new:
            problems.append(f"metric {name}: missing in the re-run")
        elif not _same(value, new[name], rel_tol):
            problems.append(f"metric {name}: original {value!r}, re-run {new[name]!r}")
    problems += [f"metric {name}: only in the re-run" for name in sorted(set(new) - set(original))]
    return problems


def _has_run(uri: str, run_id: str) -> bool:
    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).is_file():
        return False  # MLflow would create an empty store there
    try:
        MlflowClient(uri).get_run(run_id)
    except MlflowException:
        return False
    return True


def locate(run: str, tracking_uri: str | None, cwd: Path) -> tuple[str, str, list[str]]:
    """``(run_id, store URI, places searched)`` for ``run`` (an id or a run directory)."""
    record = read_run_record(Path(run)) if Path(run).is_dir() else None
    run_id = record["run_id"] if record else run
    if tracking_uri:
        return run_id, tracking_uri, [tracking_uri]
    record = record or find_run_record(run_id, cwd / "runs")
    candidates = [record["tracking_uri"]] if record else []
    if os.environ.get("MLFLOW_TRACKING_URI"):
        candidates.append(os.environ["MLFLOW_TRACKING_URI"])
    candidates.append(f"sqlite:///{cwd / 'runs' / 'mlflow.db'}")
    for uri in candidates:
        if _has_run(uri, run_id):
            return run_id, uri, candidates
    raise LookupError(candidates)


def _quoted(value: str) -> str:
    """``value`` as a quoted Hydra override value (an experiment name may hold spaces or '=')."""
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _fail(message: str, status: int = 2) -> None:
    print(f"sensorbot-rerun: {message}", file=sys.stderr)
    raise SystemExit(status)


def _choices(run: Any) -> dict[str, str]:
    text = run.data.tags.get(CHOICES_TAG)
    if text is None:
        return {}
    try:
        return dict(json.loads(text))
    except (ValueError, TypeError):
        _fail(f"run {run.info.run_id}: tag {CHOICES_TAG} is not a JSON mapping: {text!r}")
        raise AssertionError("unreachable") from None


def isolated_overrides(config: Path, folder: Path) -> list[str]:
    """Overrides that point the experiment's outside stores (``rerun_isolated``) at fresh files in ``folder``."""
    from omegaconf import OmegaConf

    from sensorbot.registry import EXPERIMENT

    cfg = OmegaConf.load(config)
    name = OmegaConf.select(cfg, "task.name", default=None)
    if name is None or name not in EXPERIMENT:
        return []
    overrides = []
    for key in EXPERIMENT.get(name).rerun_isolated:
        value = OmegaConf.select(cfg, key, default=None)
        if value is not None:
            overrides.append(f"{key}={folder / ('rerun_' + Path(str(value)).name)}")
    return overrides


def run_app(argv: list[str], env: dict[str, str]) -> int:
    """Run ``sensorbot <argv>`` in this process with ``env`` added to the environment; its exit status.

    In this process, not a new one: this one has imported MLflow already, which is most of a short run's
    start-up time.
    """
    from sensorbot import app

    try:
        with mock.patch.dict(os.environ, env):
            app.main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    return 0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="sensorbot-rerun", description=__doc__)
    parser.add_argument("run", help="an MLflow run id, or a run directory holding mlflow_run.json")
    parser.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow store holding the run (default: the store the run's directory names, then "
        "MLFLOW_TRACKING_URI, then the embedded store runs/mlflow.db here)",
    )
    parser.add_argument("--rel-tol", type=float, default=1e-9, help="relative tolerance for metrics")
    args = parser.parse_args(argv)

    from mlflow import MlflowClient
    from mlflow.exceptions import MlflowException

    try:
        run_id, uri, _ = locate(args.run, args.tracking_uri, Path.cwd())
    except LookupError as exc:
        _fail(
            f"no run {args.run!r} in {', '.join(exc.args[0])}; give the store with --tracking-uri "
            "(the run's tracking.uri) or the run's directory (runs/hydra/<date>/<time>)"
        )
    client = MlflowClient(uri)
    try:
        original = client.get_run(run_id)
    except MlflowException as exc:
        _fail(f"no run {run_id!r} in {uri}: {exc.message}; give the store with --tracking-uri")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            config = Path(client.download_artifacts(run_id, "resolved_config.yaml", tmp))
        except (MlflowException, OSError) as exc:
            _fail(f"run {run_id} has no resolved_config.yaml artifact ({exc}); only sensorbot runs re-run")
        config = config.rename(Path(tmp) / "rerun.yaml")
        out = Path(tmp) / "out"
        # the original's MLflow experiment: a re-run composed from rerun.yaml has no experiment choice to name it
        experiment = _quoted(client.get_experiment(original.info.experiment_id).name)
        command = [
            "--config-dir", tmp, "--config-name", "rerun",
            f"tracking.uri={uri}", f"tracking.experiment={experiment}",
            f"hydra.run.dir={out}", *isolated_overrides(config, Path(tmp)),
        ]  # fmt: skip
        status = run_app(command, {RERUN_OF_ENV: run_id, RERUN_CHOICES_ENV: json.dumps(_choices(original))})
        if status != 0:
            _fail(f"the re-run of {run_id} failed (exit {status})", 1)
    reruns = client.search_runs(
        [original.info.experiment_id],
        filter_string=f"tags.`sensorbot.rerun_of` = '{run_id}'",
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    if not reruns:
        _fail(f"the re-run of {run_id} left no run in {uri}", 1)
    new = reruns[0]
    problems = []
    for tag, value in original.data.tags.items():
        if tag.startswith("sensorbot.dataset_hash.") and new.data.tags.get(tag) != value:
            problems.append(f"{tag}: original {value}, re-run {new.data.tags.get(tag)} (the data changed)")
    problems += compare(original.data.metrics, new.data.metrics, args.rel_tol)
    if problems:
        print(f"sensorbot-rerun: run {new.info.run_id} differs from {run_id}:", file=sys.stderr)
        for line in problems:
            print(f"  {line}", file=sys.stderr)
        raise SystemExit(1)
    compared = sum(not is_timing(m) for m in original.data.metrics)
    skipped = len(original.data.metrics) - compared
    print(
        f"sensorbot-rerun: run {new.info.run_id} reproduces {run_id} in {uri} "
        f"({compared} metrics equal, {skipped} timings not compared, data hashes equal)"
    )


if __name__ == "__main__":
    main()
