"""Real PostgreSQL: a sweep tracked by a real ``mlflow server`` on it, and the spectral library on it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import sqlalchemy

from sensorbot.registry import DATASET, build
from sensorbot.spectra.library import LibraryError, SpectralLibrary
from tests.conftest import run_app, store_runs
from tests.services import create_database, mlflow_server, postgres_server

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def postgres() -> Iterator[str]:
    with postgres_server() as url:
        yield url


def test_a_sweep_against_an_mlflow_server_on_postgresql_is_queried_back(postgres: str, tmp_path: Path) -> None:
    backend = create_database(postgres, "mlflow")
    with mlflow_server(backend, tmp_path / "artifacts", tmp_path / "mlflow.log") as url:
        result = run_app(tmp_path, "classifier=lda,knn", f"tracking.uri={url}", multirun=True)
        assert result.returncode == 0, result.output
        runs = store_runs(url)
    engine = sqlalchemy.create_engine(backend)
    with engine.connect() as conn:
        rows = conn.execute(sqlalchemy.text("SELECT run_uuid, status FROM runs")).all()
    engine.dispose()
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    assert len(parents) == 1 and len(children) == 2
    assert {c.data.params["classifier.name"] for c in children} == {"lda", "knn"}
    assert all(c.info.status == "FINISHED" and c.data.metrics["accuracy"] > 0.9 for c in children)
    assert {row.run_uuid for row in rows} == {r.info.run_id for r in runs}, "runs live in the PostgreSQL store"
    assert not (tmp_path / "runs" / "mlflow.db").exists(), "nothing went to the embedded store"


def test_the_spectral_library_runs_on_postgresql(postgres: str) -> None:
    library = SpectralLibrary(create_database(postgres, "library"))
    data = build(DATASET, {"name": "rampp"}).load()
    report = library.import_set(data)
    distinct = len(np.unique(data.intensities, axis=0))  # RaMPP holds a few byte-identical spectra
    assert report.n_imported == distinct == library.count()
    assert library.import_set(data).n_imported == 0, "re-import must detect every duplicate by content hash"

    sea = library.query_set({"water": "SW"})
    first_seen: dict[bytes, int] = {}
    for i, row in enumerate(data.intensities):
        first_seen.setdefault(row.tobytes(), i)  # a duplicate keeps the metadata of its first import
    kept = sorted(first_seen.values())
    expected = np.unique(data.intensities[[i for i in kept if data.metadata["water"][i] == "SW"]], axis=0)
    assert np.array_equal(np.unique(sea.intensities, axis=0), expected)
    assert library.query_ids({"water": "SW'; DROP TABLE spectra; --"}) == []
    assert library.count() == distinct

    broken = data.subset([0, 1])
    broken.intensities[1, 5] = np.nan
    before = library.count()
    with pytest.raises(LibraryError, match="NaN"):
        library.import_set(broken)
    assert library.count() == before
