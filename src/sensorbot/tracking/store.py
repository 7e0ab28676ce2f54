"""Where runs are tracked: the embedded SQLite store by default, any MLflow tracking URI otherwise.

DESIGN §4: the default store is SQLite at ``runs/mlflow.db`` (an absolute path: MLflow 3 refuses the
old ``./mlruns`` file store) with artifacts under ``runs/artifacts``; ``tracking.uri`` points at any
other store (e.g. an ``http://`` MLflow server backed by PostgreSQL). Artifacts of a ``sqlite:///``
store default to ``artifacts/`` beside its file, never to the folder sensorbot was launched from; a
database server URI needs ``tracking.artifact_root``.

Waits are bounded: requests to an MLflow server time out after ``tracking.timeout_s`` (connect and
read) and are retried ``tracking.retries`` times with a short backoff (MLflow's own defaults wait
minutes); a store that still fails is one :class:`TrackingError` line naming the URI. Store errors
(a corrupt or locked SQLite file) name the config key and the file.
"""

from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sensorbot.paths import write_atomic
from sensorbot.registry import ConfigError
from sensorbot.tracking.sqlite_template import create_store

log = logging.getLogger(__name__)

DEFAULT_EXPERIMENT = "sensorbot"
DEFAULT_TIMEOUT_S = 10.0
DEFAULT_RETRIES = 2
BACKOFF_FACTOR_S = 1  # MLflow reads it as an integer; urllib3 then waits 1, 2, 4 ... s between tries
SQLITE_HEADER = b"SQLite format 3\x00"
DATABASE_SCHEMES = ("postgresql", "mysql", "mssql")
RUN_RECORD = "mlflow_run.json"


class TrackingError(RuntimeError):
    """The tracking store could not be used; the run must not pretend it was recorded."""


@dataclass(frozen=True)
class TrackingSettings:
    """Resolved tracking location: MLflow URI, artifact root for new experiments, experiment name."""

    uri: str
    artifact_root: str | None
    experiment: str
    key: str = "tracking.uri"
    timeout_s: float = DEFAULT_TIMEOUT_S
    retries: int = DEFAULT_RETRIES

    def apply_waits(self) -> None:
        """Bound MLflow's HTTP waits in this process and the workers it starts (they inherit the env)."""
        os.environ["MLFLOW_HTTP_REQUEST_TIMEOUT"] = str(max(1, round(self.timeout_s)))
        os.environ["MLFLOW_HTTP_REQUEST_MAX_RETRIES"] = str(self.retries)
        os.environ["MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR"] = str(BACKOFF_FACTOR_S if self.retries else 0)
        os.environ["MLFLOW_HTTP_REQUEST_BACKOFF_JITTER"] = "0"

    def store_file(self) -> Path | None:
        return Path(self.uri.removeprefix("sqlite:///")) if self.uri.startswith("sqlite:///") else None

    def error(self, exc: BaseException, doing: str) -> TrackingError:
        """One line for a store that failed while ``doing`` something: key, URI or file, and the cause."""
        cause = " ".join(str(getattr(exc, "message", None) or exc).split())
        # SQLAlchemy appends the statement and a link to its docs; the driver's own words come first
        cause = re.sub(r"\s*\[SQL: .*|\s*\(Background on this error at: [^)]*\)", "", cause)[:400] or type(exc).__name__
        db = self.store_file()
        if db is not None:
            hint = "another process holds it locked" if "locked" in cause else "is it an MLflow SQLite store?"
            return TrackingError(f"{self.key}: the tracking store {db} cannot be used to {doing} ({cause}; {hint})")
        if self.uri.startswith(("http://", "https://")):
            return TrackingError(
                f"{self.key}: the MLflow tracking server {self.uri} failed to {doing} within {self.timeout_s:g} s "
                f"x {self.retries + 1} tries (tracking.timeout_s, tracking.retries): {cause}"
            )
        return TrackingError(f"{self.key}: the tracking store {self.uri} cannot be used to {doing} ({cause})")


def _check_writable(folder: Path, key: str) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{key}: cannot create the tracking folder {folder} ({exc.strerror}).") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}: the tracking folder {folder} is not writable; choose another tracking.root.")


def check_sqlite_file(db: Path, key: str) -> None:
    """Refuse, before any work, a store file that is not an SQLite database (e.g. truncated or overwritten)."""
    if not db.is_file() or db.stat().st_size == 0:
        return
    with db.open("rb") as handle:
        header = handle.read(len(SQLITE_HEADER))
    if header != SQLITE_HEADER:
        raise ConfigError(f"{key}: the tracking store {db} is not an SQLite database (corrupt or another file)")


def _waits(tracking: Any) -> tuple[float, int]:
    try:
        timeout_s = float(tracking.get("timeout_s") or DEFAULT_TIMEOUT_S)
        retries = int(tracking.get("retries") if tracking.get("retries") is not None else DEFAULT_RETRIES)
    except (TypeError, ValueError):
        raise ConfigError(
            f"tracking.timeout_s / tracking.retries: expected a number of seconds and a count, got "
            f"{tracking.get('timeout_s')!r} / {tracking.get('retries')!r}"
        ) from None
    if timeout_s <= 0 or retries < 0:
        raise ConfigError(f"tracking.timeout_s must be > 0 and tracking.retries >= 0, got {timeout_s:g} / {retries}")
    return timeout_s, retries


def check_server(uri: str, timeout_s: float = 5.0) -> None:
    """Fail fast, before any work, when the MLflow server at ``uri`` does not answer its health check."""
    import requests

    try:
        response = requests.get(f"{uri.rstrip('/')}/health", timeout=timeout_s)
    except requests.RequestException as exc:
        raise ConfigError(
            f"tracking.uri: cannot reach the MLflow tracking server at {uri} ({type(exc).__name__}); "
            "start the server or fix tracking.uri."
        ) from None
    if response.status_code != 200:
        raise ConfigError(f"tracking.uri: {uri}/health answered HTTP {response.status_code}; is it an MLflow server?")


def resolve_tracking(tracking: Any, base_dir: Path, experiment: str | None = None) -> TrackingSettings:
    """Resolve the ``tracking`` config node against ``base_dir`` (the directory the user launched from).

    ``tracking.uri`` wins when set; otherwise ``tracking.root`` (default ``runs``) holds ``mlflow.db``
    and ``artifacts/``. ``tracking.experiment`` (or ``experiment``) names the MLflow experiment.
    """
    tracking = tracking or {}
    name = tracking.get("experiment") or experiment or DEFAULT_EXPERIMENT
    timeout_s, retries = _waits(tracking)
    uri = tracking.get("uri")
    if uri:
        uri = str(uri)
        artifacts = tracking.get("artifact_root")
        artifacts = str(artifacts) if artifacts else None
        if uri.startswith("sqlite:///"):
            db = Path(uri.removeprefix("sqlite:///"))
            _check_writable(db.parent, "tracking.uri")
            check_sqlite_file(db, "tracking.uri")
            artifacts = artifacts or (db.parent / "artifacts").as_uri()
            create_store(db, artifacts)
        elif uri.startswith(("http://", "https://")):
            check_server(uri, timeout_s)
        elif uri.split(":", 1)[0].split("+", 1)[0] in DATABASE_SCHEMES and not artifacts:
            raise ConfigError(
                f"tracking.artifact_root: tracking.uri={uri} is a database, which holds no files; give "
                "tracking.artifact_root (a folder or URI all runs can write to)"
            )
        settings = TrackingSettings(uri, artifacts, name, "tracking.uri", timeout_s, retries)
        settings.apply_waits()
        return settings
    root = Path(tracking.get("root") or "runs")
    if not root.is_absolute():
        root = (base_dir / root).resolve()
    _check_writable(root, "tracking.root")
    db = root / "mlflow.db"
    if db.exists() and not os.access(db, os.W_OK):
        raise ConfigError(f"tracking.root: the tracking database {db} is read-only.")
    check_sqlite_file(db, "tracking.root")
    create_store(db, (root / "artifacts").as_uri())
    return TrackingSettings(f"sqlite:///{db}", (root / "artifacts").as_uri(), name, "tracking.root", timeout_s, retries)


def ensure_experiment(client: Any, settings: TrackingSettings) -> str:
    """The id of the settings' MLflow experiment, created (with its artifact root) if absent."""
    from mlflow.exceptions import MlflowException

    try:
        found = client.get_experiment_by_name(settings.experiment)
        if found is not None:
            return found.experiment_id
        return client.create_experiment(settings.experiment, artifact_location=settings.artifact_root)
    except MlflowException as exc:
        if "already exists" in str(exc):
            return client.get_experiment_by_name(settings.experiment).experiment_id
        if "database is locked" in str(exc):
            raise
        raise settings.error(exc, f"open the experiment {settings.experiment!r}") from None
    except Exception as exc:  # noqa: BLE001 - SQLAlchemy, sqlite3, requests and OS errors all mean "unusable store"
        if "database is locked" in str(exc):
            raise  # retried by the caller
        raise settings.error(exc, f"open the experiment {settings.experiment!r}") from None


def write_run_record(output_dir: Path, run_id: str, uri: str) -> Path:
    """Write ``mlflow_run.json`` (run id, tracking URI) into a run directory.

    ``sensorbot-rerun`` finds a run's store from it: a run id alone names no store, and a run logged
    with ``tracking.uri=...`` is in none of the default places.
    """
    path = Path(output_dir) / RUN_RECORD
    write_atomic(path, json.dumps({"run_id": run_id, "tracking_uri": uri}, indent=2) + "\n")
    return path


def read_run_record(path: Path) -> dict[str, str] | None:
    """The run record at ``path`` (a file or a run directory), or None if absent or unreadable."""
    path = Path(path)
    if path.is_dir():
        path = path / RUN_RECORD
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and {"run_id", "tracking_uri"} <= set(record) else None


def find_run_record(run_id: str, root: Path, max_depth: int = 4) -> dict[str, str] | None:
    """The record of ``run_id`` among the run directories below ``root`` (Hydra's ``runs/hydra/<date>/<time>``,
    ``runs/multirun/<date>/<time>/<job>``), searched at most ``max_depth`` folders deep."""
    for depth in range(1, max_depth + 1):
        for path in sorted(Path(root).glob("/".join(["*"] * depth) + f"/{RUN_RECORD}")):
            record = read_run_record(path)
            if record is not None and record["run_id"] == run_id:
                return record
    return None
