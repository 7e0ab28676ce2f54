"""Band table and lookup: the shipped table, polystyrene assignments, a lab's own table, malformed rows."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from sensorbot.registry import ANALYSIS, ConfigError, build
from sensorbot.spectra.band_lookup import COLUMNS, DEFAULT_TABLE, BandTable

HEADER = ",".join(COLUMNS)


def test_shipped_table_is_complete_and_cited() -> None:
    table = build(ANALYSIS, {"name": "band_lookup"}).table()
    assert table.problems == []
    bands = table.bands
    assert len(bands) >= 100
    assert set(bands["category"]) >= {"protein", "lipid", "nucleic_acid", "carbohydrate", "polymer", "mineral"}
    assert (bands["reference"].str.len() > 20).all()
    assert bands["position_cm"].is_monotonic_increasing
    # the rows are the file's rows: compare with pandas' own CSV parser
    oracle = pd.read_csv(DEFAULT_TABLE, comment="#")
    assert len(oracle) == len(bands)
    assert sorted(oracle["position_cm"].tolist()) == bands["position_cm"].tolist()


def test_polystyrene_bands_are_assigned() -> None:
    lookup = build(ANALYSIS, {"name": "band_lookup", "tolerance_cm": 5.0})
    hits = lookup.lookup([1001.0, 1602.0, 1031.0, 3054.0, 620.0])
    for position in (1001.0, 1602.0, 1031.0, 3054.0, 620.0):
        rows = hits[hits["query_cm"] == position]
        assert "polystyrene" in rows["component"].tolist(), position
        assert rows["offset_cm"].abs().le(5.0).all()
        assert rows["offset_cm"].abs().is_monotonic_increasing  # nearest first
    # phenylalanine's ring breathing (1004) sits next to polystyrene's (1001.4): both are candidates
    assert {"polystyrene", "phenylalanine"} <= set(lookup.table().components_near(1002.0, 5.0))
    assert lookup.lookup([2500.0]).empty


def test_row_tolerance_widens_the_match() -> None:
    table = build(ANALYSIS, {"name": "band_lookup", "tolerance_cm": 2.0}).table()
    # amide I (alpha helix) at 1655 carries its own 10 cm^-1 tolerance; phenylalanine at 1004 does not
    assert "amide I (alpha helix)" in table.components_near(1663.0, 2.0)
    assert "phenylalanine" not in table.components_near(1008.0, 2.0)


def test_malformed_rows_are_reported_and_skipped(tmp_path: Path) -> None:
    bad = tmp_path / "lab.csv"
    bad.write_text(
        "# a lab's table\n"
        f"{HEADER}\n"
        "1085,,calcite,mineral,v1,Lab notebook 12\n"
        "abc,,nothing,mineral,x,ref\n"
        "900,,no reference,mineral,x,\n"
        "950,-3,negative tolerance,mineral,x,ref\n"
        "1000,,too,many,fields,here,extra\n"
        "777,4,our marker,polymer,ring,Our lab 2024\n"
    )
    table = BandTable.read([bad])
    assert table.bands["component"].tolist() == ["our marker", "calcite"]
    assert len(table.problems) == 4
    joined = "\n".join(table.problems)
    for line, words in ((4, "not a number"), (5, "empty reference"), (6, "tolerance_cm"), (7, "fields")):
        assert f"lab.csv:{line}:" in joined and words in joined


def test_lab_table_extends_or_replaces_the_shipped_one(tmp_path: Path) -> None:
    own = tmp_path / "own.csv"
    own.write_text(f"{HEADER}\n2330,,diamond-like carbon,mineral,G band,Our lab 2024\n")
    extended = build(ANALYSIS, {"name": "band_lookup", "extra_paths": [str(own)]}).table()
    shipped = build(ANALYSIS, {"name": "band_lookup"}).table()
    assert len(extended) == len(shipped) + 1
    assert extended.components_near(2331.0) == ["diamond-like carbon"]
    replaced = build(ANALYSIS, {"name": "band_lookup", "path": str(own)}).table()
    assert len(replaced) == 1


def test_categories_filter_and_errors(tmp_path: Path) -> None:
    tissue = build(ANALYSIS, {"name": "band_lookup", "categories": ["protein", "lipid", "nucleic_acid"]}).table()
    assert "polystyrene" not in tissue.components_near(1001.4)
    assert "phenylalanine" in tissue.components_near(1001.4)
    with pytest.raises(ConfigError, match="not categories"):
        build(ANALYSIS, {"name": "band_lookup", "categories": ["proteins"]}).table()
    with pytest.raises(ConfigError, match="does not exist"):
        build(ANALYSIS, {"name": "band_lookup", "path": str(tmp_path / "missing.csv")}, where="bands")
    empty = tmp_path / "empty.csv"
    empty.write_text(f"{HEADER}\nx,,a,b,c,d\n")
    with pytest.raises(ConfigError, match="no valid band rows"):
        build(ANALYSIS, {"name": "band_lookup", "path": str(empty)}).table()
    headless = tmp_path / "headless.csv"
    headless.write_text("position,name\n1,a\n")
    with pytest.raises(ConfigError, match="header lacks"):
        build(ANALYSIS, {"name": "band_lookup", "path": str(headless)}).table()


def test_annotate_adds_components() -> None:
    table = build(ANALYSIS, {"name": "band_lookup"}).table()
    peaks = pd.DataFrame({"centre_cm": [1001.2, 2500.0]})
    out = table.annotate(peaks, 5.0)
    assert "polystyrene" in out["components"][0]
    assert out["components"][1] == ""
