"""Spectral library on SQLite: import -> query round trip, duplicates, all-or-nothing imports, bound
parameters (an SQL-injection string is just a value), queries checked against pandas filtering."""

import numpy as np
import pandas as pd
import pytest
from sqlalchemy import inspect

from sensorbot.registry import DATASET, build
from sensorbot.spectra.library import LibraryError, SpectralLibrary
from sensorbot.spectra.model import SpectralSet, Spectrum


def make_set(n=60, seed=0):
    rng = np.random.default_rng(seed)
    axis = np.linspace(400, 1800, 50)
    meta = pd.DataFrame(
        {
            "organ": rng.choice(["colon", "skin", "liver"], n),
            "laser": rng.choice([532, 785], n),
            "patient": [f"P{i % 7}" for i in range(n)],
            "power_mW": rng.uniform(1, 100, n).round(2),
            "source": [f"/data/s{i}.txt" for i in range(n)],
            "name": [f"s{i}" for i in range(n)],
        }
    )
    labels = rng.choice(["normal", "adenoma", "carcinoma"], n)
    return SpectralSet(axis, rng.normal(size=(n, axis.size)), labels, meta)


@pytest.fixture
def library(tmp_path):
    return SpectralLibrary(str(tmp_path / "lib.db"))


def test_import_query_round_trip_matches_pandas_filter(library):
    data = make_set()
    report = library.import_set(data)
    assert report.n_imported == len(data) and library.count() == len(data)
    frame = data.metadata.assign(label=data.labels)
    expected = frame[
        (frame.organ == "colon") & frame.label.isin(["adenoma", "carcinoma"]) & (frame.laser == 785)
    ].index.tolist()
    found = library.query({"organ": "colon", "label": ["adenoma", "carcinoma"], "laser": 785})
    assert [s.metadata["name"] for s in found] == [f"s{i}" for i in expected]
    for s, i in zip(found, expected, strict=True):
        np.testing.assert_array_equal(s.intensities, data.intensities[i])
        np.testing.assert_array_equal(s.wavenumbers, data.wavenumbers)
        assert s.metadata["patient"] == data.metadata.loc[i, "patient"]
    ranged = library.query_ids({"power_mW": {">=": 20, "<": 50}, "patient": {"not in": ["P0", "P1"]}})
    mask = (frame.power_mW >= 20) & (frame.power_mW < 50) & ~frame.patient.isin(["P0", "P1"])
    assert len(ranged) == int(mask.sum()) > 0
    as_set = library.query_set({"organ": "skin"})
    assert len(as_set) == int((frame.organ == "skin").sum())
    assert set(as_set.labels) <= {"normal", "adenoma", "carcinoma"}


def test_duplicates_detected_by_content_hash(library):
    data = make_set(10)
    library.import_set(data)
    again = library.import_set(data.subset([0, 1, 2]))
    assert again.n_imported == 0 and again.duplicates == [0, 1, 2]
    twice = SpectralSet.concat([make_set(3, seed=5), make_set(3, seed=5)])
    report = library.import_set(twice)
    assert report.imported == [0, 1, 2] and report.duplicates == [3, 4, 5]
    with pytest.raises(LibraryError, match="duplicate"):
        library.import_set(make_set(4, seed=9).subset([0, 0]), on_duplicate="error")
    assert library.count() == 13


def test_failed_bulk_import_leaves_library_unchanged(library, monkeypatch):
    library.import_set(make_set(5))
    before = library.metadata_table()

    def fail(conn, rows):
        raise RuntimeError("disk full while writing metadata")

    monkeypatch.setattr(library, "_insert_metadata", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        library.import_set(make_set(20, seed=3))
    monkeypatch.undo()
    pd.testing.assert_frame_equal(library.metadata_table(), before)
    bad = [Spectrum(np.arange(3.0), [1.0, np.nan, 2.0], {"name": "nan"})]
    with pytest.raises(LibraryError, match="NaN"):
        library.import_spectra(make_set(3, seed=4).spectra() + bad)
    assert library.count() == 5


def test_sql_injection_string_is_only_a_value(library):
    data = make_set(8)
    evil = "colon'; DROP TABLE spectra; --"
    data.metadata.loc[0, "organ"] = evil
    library.import_set(data)
    assert library.query_ids({"organ": "x' OR '1'='1"}) == []
    assert len(library.query({"organ": evil})) == 1
    assert library.query_ids({"x' OR 1=1 --": "colon"}) == []
    assert {"spectra", "axes", "spectrum_metadata"} <= set(inspect(library.engine).get_table_names())
    assert library.count() == 8
    with pytest.raises(LibraryError, match="unknown operator"):
        library.query_ids({"organ": {"; DROP": 1}})


def test_library_query_dataset_and_group(library, tmp_path):
    library.import_set(make_set(30))
    node = {
        "name": "library_query",
        "url": str(tmp_path / "lib.db"),
        "where": {"organ": "liver"},
        "label_by": "patient",
    }
    data = build(DATASET, node).load()
    assert len(data) == len(library.query_ids({"organ": "liver"}))
    assert set(data.labels) <= {f"P{i}" for i in range(7)}
    group = library.query_group("liver", {"organ": "liver"})
    assert len(group.files) == len(data)


def test_folder_import_keeps_each_files_axis(library, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.txt").write_text("100\t1\n200\t2\n300\t3\n")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "y.txt").write_text("150\t5\n250\t6\n")
    report = library.import_files([str(tmp_path)], pattern="*.txt")
    assert report.n_imported == 2
    (b,) = library.query({"group": "b"})
    np.testing.assert_array_equal(b.wavenumbers, [150, 250])


def test_queries_compile_with_bound_parameters_for_postgresql(library):
    from sqlalchemy import select
    from sqlalchemy.dialects import postgresql

    from sensorbot.spectra.library import spectra

    evil = "colon'; DROP TABLE spectra; --"
    stmt = select(spectra.c.id).where(library._condition("organ", evil), library._condition("laser", {">=": 785}))
    compiled = stmt.compile(dialect=postgresql.dialect())
    assert evil not in str(compiled) and "785" not in str(compiled)
    assert evil in compiled.params.values() and 785.0 in compiled.params.values()


def test_long_metadata_text_is_kept_whole_in_the_spectrum(library):
    data = make_set(2)
    data.metadata["comment"] = ["x" * 5000, "short"]
    library.import_set(data)
    (long_one,) = library.query({"name": "s0"})
    assert long_one.metadata["comment"] == "x" * 5000
    assert library.query_ids({"comment": "short"}) == [2]


def test_query_of_a_missing_library_is_an_error_not_a_new_file(tmp_path):
    dataset = build(DATASET, {"name": "library_query", "url": str(tmp_path / "none.db")})
    with pytest.raises(LibraryError, match="no spectral library"):
        dataset.load()
    assert not (tmp_path / "none.db").exists()


def test_explicit_sqlalchemy_url(tmp_path):
    library = SpectralLibrary(f"sqlite:///{tmp_path / 'by_url.db'}")
    library.import_set(make_set(4))
    assert library.url.startswith("sqlite:///") and (tmp_path / "by_url.db").is_file()
    assert SpectralLibrary(str(tmp_path / "by_url.db")).count() == 4


def test_query_copies_to_local_files_and_group(library, tmp_path):
    from sensorbot.registry import READER

    data = make_set(12)
    library.import_set(data)
    group = library.query_group("skin", {"organ": "skin"}, copy_to=tmp_path / "copies")
    expected = np.flatnonzero(data.metadata["organ"].to_numpy() == "skin")
    assert len(group) == len(expected) > 0
    reader = build(READER, "text")
    for path, i in zip(group.files, expected, strict=True):
        (copy,) = reader.read(path)
        np.testing.assert_array_equal(copy.intensities, data.intensities[i])  # %.17g is lossless
        np.testing.assert_array_equal(copy.wavenumbers, data.wavenumbers)
