"""Shared fixtures: run the ``sensorbot`` app end to end against a temporary MLflow store."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
#: Small real files the tests carry with them (licences beside them).
TEST_DATA = REPO / "tests" / "data"


@contextmanager
def lab_build_lock() -> Iterator[None]:
    """Hold while building or installing examples/lab_extension: pip builds it in its own folder (egg-info),
    and test files run in parallel pytest workers."""
    with open(Path(tempfile.gettempdir()) / "sensorbot-lab-build.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def in_ci() -> bool:
    """True when the environment variable ``CI`` is set to anything but empty, ``0`` or ``false``."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


def require_shared(*parts: str) -> Path:
    """``SHARED_DATA / parts`` if it exists; otherwise skip the test, or fail it when running in CI.

    Every test that needs ``../shared/data`` goes through here, so that in CI a missing data folder
    cannot silently turn the oracles off.
    """
    path = SHARED_DATA.joinpath(*parts)
    if path.exists():
        return path
    message = f"shared data not found: looked for {path} (the data folder ../shared/data beside the checkout {REPO})"
    if in_ci():
        pytest.fail(f"{message}; CI is set, so a test that needs it fails instead of skipping", pytrace=False)
    pytest.skip(message)


@dataclass
class AppResult:
    """What one ``sensorbot`` invocation left behind."""

    returncode: int
    output: str
    tracking_uri: str
    output_dir: Path
    metrics: dict[str, float] = field(default_factory=dict)
    run_id: str | None = None

    def client(self) -> Any:
        from mlflow import MlflowClient

        return MlflowClient(self.tracking_uri)

    def runs(self) -> list[Any]:
        """Every run in the store, oldest first."""
        return store_runs(self.tracking_uri)


def store_uri(root: Path) -> str:
    return f"sqlite:///{root / 'runs' / 'mlflow.db'}"


def store_runs(uri: str) -> list[Any]:
    """Every run in the MLflow store at ``uri``, oldest first."""
    from mlflow import MlflowClient

    client = MlflowClient(uri)
    experiments = client.search_experiments()
    runs = client.search_runs([e.experiment_id for e in experiments], max_results=1000)
    return sorted(runs, key=lambda r: r.info.start_time)


def run_app(
    root: Path, *overrides: str, multirun: bool = False, timeout: float = 600, python: str = sys.executable
) -> AppResult:
    """Run ``python -m sensorbot.app`` with its store under ``root``; returns the result."""
    out = root / ("multirun" if multirun else "out")
    given = dict(o.split("=", 1) for o in overrides if "=" in o)
    out = Path(given.get("hydra.sweep.dir" if multirun else "hydra.run.dir", out))
    defaults = [f"tracking.root={root / 'runs'}", f"hydra.run.dir={out}", f"hydra.sweep.dir={out}"]
    args = [
        python,
        "-m",
        "sensorbot.app",
        *(["-m"] if multirun else []),
        *overrides,
        *(d for d in defaults if d.split("=", 1)[0] not in given),
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "HYDRA_FULL_ERROR": "0"}
    proc = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=timeout, env=env)
    uri = store_uri(root)
    result = AppResult(proc.returncode, proc.stdout + proc.stderr, uri, out)
    metrics_file = out / "metrics.json"
    if metrics_file.exists():
        result.metrics = json.loads(metrics_file.read_text())
    if (root / "runs" / "mlflow.db").exists() and not multirun:
        runs = result.runs()
        if runs:
            result.run_id = runs[-1].info.run_id
    return result


@pytest.fixture
def sensorbot_app(tmp_path: Path):
    """``sensorbot_app("experiment=x", "key=v", multirun=False)`` → :class:`AppResult`."""

    def call(*overrides: str, multirun: bool = False, timeout: float = 600) -> AppResult:
        return run_app(tmp_path, *overrides, multirun=multirun, timeout=timeout)

    return call


@pytest.fixture
def shared_data() -> Path:
    """The shared data folder (skips outside CI when absent, fails in CI: see :func:`require_shared`)."""
    return require_shared()


#: Test files that take minutes, longest first (durations of a full run on 2 cores: 550, 320, 290, 180, 150 s,
#: then about 100 s each). They are scheduled first: the Makefile runs one file per pytest-xdist worker
#: (``--dist loadfile``) in this order (``--no-loadscope-reorder``), so the short files fill in at the end and
#: the workers finish together. xdist's own order (most tests first) left the longest file, two tests, to the end.
LONG_FILES = (
    "sweeps/test_rerun_every_experiment.py",
    "sweeps/test_run_lifecycle.py",
    "foundation/test_app.py",
    "guidance/test_guidance_experiments.py",
    "calibration/test_calibrate_then_guide.py",
    "sweeps/test_rerun.py",
    "sweeps/test_optuna_and_parallel.py",
    "sweeps/test_dashboard.py",
    "spectra_data/test_instrument_calibration.py",
    "sweeps/test_tracking_server.py",
    "sweeps/test_launchers.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Move the tests of :data:`LONG_FILES` to the front, in that order; the rest keep their order."""
    missing = [name for name in LONG_FILES if not (REPO / "tests" / name).is_file()]
    if missing:
        raise pytest.UsageError(f"tests/conftest.py LONG_FILES names test files that do not exist: {missing}")
    rank = {f"tests/{name}": i for i, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(LONG_FILES)))
