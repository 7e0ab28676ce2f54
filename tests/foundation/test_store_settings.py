"""Tracking settings: a SQLite tracking.uri keeps its artifacts beside the database, not in ./mlruns; a new
database is created readable as the umask says, like any file MLflow itself writes."""

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from sensorbot.tracking.sqlite_template import create_store
from sensorbot.tracking.store import find_run_record, read_run_record, resolve_tracking, write_run_record


def test_sqlite_uri_puts_artifacts_beside_the_database(tmp_path: Path) -> None:
    settings = resolve_tracking({"uri": f"sqlite:///{tmp_path / 'store' / 'mlflow.db'}"}, Path("/nonexistent"))
    assert settings.artifact_root == (tmp_path / "store" / "artifacts").as_uri()
    given = resolve_tracking({"uri": f"sqlite:///{tmp_path / 'm.db'}", "artifact_root": "file:///elsewhere"}, tmp_path)
    assert given.artifact_root == "file:///elsewhere"


def test_run_records_are_found_by_run_id_below_the_runs_folder(tmp_path: Path) -> None:
    for i, folder in enumerate(["hydra/2026-12-17/05-41-21", "multirun/2026-12-17/06-00-00/3"]):
        (tmp_path / "runs" / folder).mkdir(parents=True)
        write_run_record(tmp_path / "runs" / folder, f"{i:032x}", f"sqlite:////store{i}.db")
    found = find_run_record(f"{1:032x}", tmp_path / "runs")
    assert found == {"run_id": f"{1:032x}", "tracking_uri": "sqlite:////store1.db"}
    assert find_run_record("f" * 32, tmp_path / "runs") is None
    assert read_run_record(tmp_path / "runs" / "hydra/2026-12-17/05-41-21")["tracking_uri"] == "sqlite:////store0.db"
    assert read_run_record(tmp_path / "nothing") is None


@pytest.fixture
def umask_022() -> Iterator[None]:
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def test_a_new_sqlite_store_gets_the_umasks_permissions_not_a_temporary_files(tmp_path: Path, umask_022: None) -> None:
    db = tmp_path / "runs" / "mlflow.db"
    create_store(db, None)
    assert stat.S_IMODE(db.stat().st_mode) == 0o644  # tempfile's staging would leave it 0600: unreadable to the lab
    assert sorted(p.name for p in db.parent.iterdir()) == ["mlflow.db"]  # the staged copy is gone
