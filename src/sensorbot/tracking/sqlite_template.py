"""New embedded MLflow stores from a migrated template instead of running MLflow's migrations each time.

MLflow creates a new SQLite store by running its whole Alembic migration history (about 50 steps: 5 to
15 s on this project's machines), which every new store pays — each ``tracking.root`` of a sweep
campaign, each test. The first store created with a given MLflow version is made by MLflow itself and
kept, empty, in the user's cache (``$XDG_CACHE_HOME/sensorbot`` or ``~/.cache/sensorbot``); later new
stores are copies of it. A copy is exactly the schema MLflow made (MLflow checks its revision when it
opens the store), with the default experiment's artifact location set to the new store's own artifact
root. Any failure falls back to letting MLflow create the store.

Opening any SQL store, MLflow also loads its ~140 migration scripts to find their head revision, which
is a constant of the installed MLflow version; :func:`remember_schema_head` keeps it in the same cache
so that later processes read it instead (MLflow still compares it with the store's own revision).
"""

from __future__ import annotations

import logging
import os
import shutil
import sqlite3
import tempfile
from importlib.metadata import version
from pathlib import Path

from sensorbot.paths import staged_file, write_atomic

log = logging.getLogger(__name__)


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sensorbot"


def _template() -> Path:
    """The migrated empty store of the installed MLflow version, made by MLflow on first use."""
    path = cache_dir() / f"mlflow-{version('mlflow')}-empty.db"
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        db = Path(tmp) / "template.db"
        store = SqlAlchemyStore(f"sqlite:///{db}", default_artifact_root=Path(tmp).as_uri())
        store.engine.dispose()
        os.replace(db, path)
    return path


def _head_file() -> Path:
    return cache_dir() / f"mlflow-{version('mlflow')}-schema-head.txt"


def remember_schema_head() -> None:
    """Make MLflow's schema check read the head revision of its migrations from the cache (once computed)."""
    import mlflow.store.db.utils as db_utils

    compute = getattr(db_utils, "_get_latest_schema_revision", None)
    if compute is None or getattr(compute, "sensorbot_cached", False):
        return
    path = _head_file()

    def cached() -> str:
        try:
            return path.read_text().strip() or _store(compute(), path)
        except OSError:
            return _store(compute(), path)

    cached.sensorbot_cached = True  # type: ignore[attr-defined]
    db_utils._get_latest_schema_revision = cached


def _store(head: str, path: Path) -> str:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, head)
    except OSError as exc:
        log.debug("cannot cache MLflow's schema head in %s: %s", path, exc)
    return head


def create_store(db: Path, artifact_root: str | None) -> None:
    """Create the SQLite store ``db`` from the template if it does not exist yet (never overwrites one)."""
    if db.exists():
        return
    try:
        template = _template()
        db.parent.mkdir(parents=True, exist_ok=True)
        fd, staged = staged_file(db)
        os.close(fd)
        try:
            shutil.copyfile(template, staged)
            if artifact_root:
                with sqlite3.connect(staged) as connection:
                    connection.execute(
                        "UPDATE experiments SET artifact_location = ? WHERE experiment_id = 0",
                        (f"{artifact_root.rstrip('/')}/0",),
                    )
                connection.close()
            os.link(staged, db)  # fails if another process created the store meanwhile: theirs is kept
        finally:
            os.unlink(staged)
    except FileExistsError:
        return
    except Exception as exc:  # noqa: BLE001 - any failure: MLflow creates the store itself, as without a template
        log.debug("no store template (%s); MLflow creates %s itself", exc, db)
