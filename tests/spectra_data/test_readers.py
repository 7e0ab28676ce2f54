"""Text, vendor and wide-table readers on real files (checked against pandas/numpy readings) and bad input."""

import logging

import numpy as np
import pandas as pd
import pytest

from sensorbot.registry import DATASET, READER, build
from sensorbot.spectra.readers.base import SpectrumFileError
from sensorbot.spectra.readers.files import sniff_reader
from tests.conftest import TEST_DATA

# One BWtek and one Horiba export of the ramanchada2 set (MIT), carried in tests/data.
R2 = TEST_DATA / "ramanchada2"


def test_two_column_descending_file_is_sorted(shared_data):
    path = shared_data / "adaptive_minmax_reference" / "ac08-30-1-newlens.txt"
    (spectrum,) = build(READER, "text").read(path)
    raw = np.loadtxt(path)
    order = np.argsort(raw[:, 0])
    assert raw[0, 0] > raw[-1, 0]  # stored descending
    np.testing.assert_array_equal(spectrum.wavenumbers, raw[order, 0])
    np.testing.assert_array_equal(spectrum.intensities, raw[order, 1])


def test_bwtek_export_uses_raman_shift_and_dark_subtracted():
    path = R2 / "FMNT-M_BW532" / "PST10_iR532_Probe_100_3000msx7.txt"
    lines = path.read_text().splitlines()
    table = next(i for i, line in enumerate(lines) if line.startswith("Pixel;"))
    frame = pd.read_csv(path, sep=";", decimal=",", skiprows=table, skipinitialspace=True)
    frame = frame[pd.to_numeric(frame["Raman Shift"], errors="coerce").notna()]
    (spectrum,) = build(READER, "bwtek").read(path)
    np.testing.assert_allclose(spectrum.wavenumbers, frame["Raman Shift"].astype(float).to_numpy())
    np.testing.assert_allclose(spectrum.intensities, frame["Dark Subtracted #1"].astype(float).to_numpy())
    assert spectrum.metadata["laser_wavelength_nm"] == pytest.approx(532.02)
    assert isinstance(sniff_reader(path), type(build(READER, "bwtek")))


def test_horiba_two_column_file():
    path = R2 / "TOP_Ho633" / "Si_HLR633_Z010_100_40sx5.txt"
    raw = np.loadtxt(path)
    (spectrum,) = build(READER, "horiba").read(path)
    np.testing.assert_array_equal(spectrum.intensities, raw[np.argsort(raw[:, 0]), 1])


@pytest.mark.parametrize(
    "content,sep",
    [
        ("100\t1.5\n200\t2.5\n300\t3.5\n", "tab"),
        ("100;1,5\n200;2,5\n300;3,5\n", "semicolon, decimal comma"),
        ("100,1.5\n200,2.5\n300,3.5\n", "comma"),
        ("  100   1.5\n 200 2.5\n300    3.5\n", "whitespace"),
        ("100\t1,5\n200\t2,5\n300\t3,5\n", "tab, decimal comma"),
        ("# exported by X\nlaser: 785 nm\nRaman shift\tcounts\n100\t1.5\n200\t2.5\n300\t3.5\n", "header lines"),
    ],
)
def test_text_layouts(tmp_path, content, sep):
    path = tmp_path / "s.txt"
    path.write_text(content)
    (spectrum,) = build(READER, "text").read(path)
    np.testing.assert_array_equal(spectrum.wavenumbers, [100, 200, 300])
    np.testing.assert_allclose(spectrum.intensities, [1.5, 2.5, 3.5])


def test_header_metadata_and_duplicates_averaged_with_warning(tmp_path, caplog):
    path = tmp_path / "dup.txt"
    path.write_text("laser: 785 nm\n300\t3\n100\t1\n200\t2\n200\t4\n")
    reader = build(READER, "text")
    with caplog.at_level(logging.WARNING):
        w, y, meta = reader.read_arrays(path)
    np.testing.assert_array_equal(w, [100, 200, 300])
    np.testing.assert_array_equal(y, [1, 3, 3])
    assert "repeated wavenumbers averaged" in caplog.text
    assert meta == {"laser": "785 nm"}


@pytest.mark.parametrize(
    "content,message",
    [
        ("", r"empty file"),
        ("1\n2\n3\n", r"line 1: only 1 column"),
        ("100\t1\n200\tabc\n300\t3\n", r"line 2: 'abc' is not a number"),
        ("100\t1\n200\tnan\n", r"line 2: intensity is NaN or inf"),
        ("100\t1\n200\tinf\n", r"line 2: intensity is NaN or inf"),
        ("100\t1\n", r"at least 2 points"),
        ("header\n100\t1\n200\t2\nmore text\n300\t3\n", r"line 4: 'more text' is not a number|line 4: 1 column"),
    ],
)
def test_bad_text_input_names_file_and_line(tmp_path, content, message):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(SpectrumFileError, match=rf"bad\.txt.*({message})"):
        build(READER, "text").read(path)


def test_fixed_header_block_refuses_text_beyond_it(tmp_path):
    path = tmp_path / "hdr.txt"
    path.write_text("title\nunits\n100\t1\n200\t2\n")
    with pytest.raises(SpectrumFileError, match=r"hdr\.txt, line 2"):
        build(READER, {"name": "text", "header_lines": 1}).read(path)
    assert len(build(READER, {"name": "text", "header_lines": 2}).read(path)) == 1


def test_wide_table_mixed_lengths_and_text_are_errors(tmp_path):
    path = tmp_path / "wide.csv"
    path.write_text("WN;A 1;B 1\n100;1;2\n200;3\n300;5;6\n")
    with pytest.raises(SpectrumFileError, match=r"wide\.csv, line 3: column 'B 1' has 2 values"):
        build(READER, "wide_table").read(path)
    path.write_text("WN;A 1;B 1\n100;1;2\n200;x;4\n")
    with pytest.raises(SpectrumFileError, match=r"wide\.csv, line 3: column 'A 1': 'x' is not a number"):
        build(READER, "wide_table").read(path)
    path.write_text("WN;A 1;B 1;\n100;1;2;\n200;3;4;\n")
    assert [s.metadata["name"] for s in build(READER, "wide_table").read(path)] == ["A 1", "B 1"]


def test_ramanchada2_146_files_with_metadata(shared_data):
    dataset = build(DATASET, {"name": "ramanchada2", "path": str(shared_data / "ramanchada2")})
    spectra = dataset.load_spectra()
    table = pd.read_csv(shared_data / "ramanchada2" / "metadata.csv", dtype=str, keep_default_na=False)
    assert len(spectra) == 146 == len(table)
    by_file = {s.metadata["filename"]: s for s in spectra}
    assert set(by_file) == set(table["filename"])
    for row in table.to_dict(orient="records")[::10]:
        meta = by_file[row["filename"]].metadata
        assert (meta["sample"], meta["device"], meta["provider"]) == (row["sample"], row["device"], row["provider"])
        assert float(meta["laser_wl"]) == float(row["laser_wl"])
    three = build(
        DATASET,
        {
            "name": "ramanchada2",
            "path": str(shared_data / "ramanchada2"),
            "materials": ["polystyrene", "calcite", "silicon"],
            "resample": {"start": 150, "stop": 1990, "step": 2, "mode": "interpolate"},
        },
    ).load()
    assert three.classes == ["calcite", "polystyrene", "silicon"]
    assert three.wavenumbers[0] == 150 and three.wavenumbers[-1] == 1990
    assert len(three) == sum(m in ("polystyrene", "calcite", "silicon") for m in dataset.table()["material"])


def test_mouse_colon_753_by_696_four_classes_144_mice(shared_data):
    data = build(
        DATASET, {"name": "mouse_colon", "path": str(shared_data / "mice_colon" / "DATA_dp_wc_bc.RData")}
    ).load()
    assert data.intensities.shape == (753, 696)
    assert data.classes == ["Adenom", "Hp", "Karzinom", "Normal"]
    assert data.metadata["mouse"].nunique() == 144
    np.testing.assert_array_equal(data.wavenumbers, np.arange(400, 1791, 2))
    assert data.metadata.loc[0, "name"].startswith(data.metadata.loc[0, "mouse"] + "_")


def test_files_dataset_groups_from_subfolders(tmp_path):
    for group, values in {"healthy": [1, 2], "tumour/grade2": [3]}.items():
        folder = tmp_path / group
        folder.mkdir(parents=True)
        for i, v in enumerate(values):
            (folder / f"s{i}.txt").write_text(f"100\t{v}\n200\t{v}\n")
    (tmp_path / "top.txt").write_text("100\t9\n200\t9\n")
    (tmp_path / "notes.md").write_text("ignored by the pattern")
    data = build(DATASET, {"name": "files", "paths": [str(tmp_path)], "pattern": "*.txt"}).load()
    assert sorted(data.labels.tolist()) == sorted(["healthy", "healthy", "tumour/grade2", tmp_path.name])
    assert data.intensities[data.labels == "tumour/grade2", 0].tolist() == [3.0]


def test_files_dataset_different_axes_need_resample(tmp_path):
    (tmp_path / "a.txt").write_text("100\t1\n200\t2\n300\t3\n")
    (tmp_path / "b.txt").write_text("150\t1\n250\t2\n")
    with pytest.raises(ValueError, match="different wavenumber axes.*resample"):
        build(DATASET, {"name": "files", "paths": [str(tmp_path)]}).load()


def test_several_folders_and_single_files(tmp_path):
    for folder, value in (("a", 1), ("b", 2)):
        (tmp_path / folder / "sub").mkdir(parents=True)
        (tmp_path / folder / "sub" / "x.txt").write_text(f"100\t{value}\n200\t{value}\n")
    (tmp_path / "single.txt").write_text("100\t7\n200\t7\n")
    node = {"name": "files", "paths": [str(tmp_path / "a"), str(tmp_path / "b"), str(tmp_path / "single.txt")]}
    data = build(DATASET, node).load()
    assert data.labels.tolist() == ["sub", "sub", tmp_path.name]
    assert data.intensities[:, 0].tolist() == [1.0, 2.0, 7.0]


def test_spectral_set_numpy_and_pandas_round_trips():
    from sensorbot.spectra.model import SpectralSet

    data = build(DATASET, {"name": "rampp"}).load().subset(np.arange(0, 129, 16))
    w, X, y = data.to_numpy()
    again = SpectralSet.from_numpy(w, X, y, data.metadata)
    np.testing.assert_array_equal(again.intensities, data.intensities)
    frame = data.to_pandas()
    assert frame.shape == (len(data), 1 + len(data.metadata.columns) + data.n_points)
    back = SpectralSet.from_pandas(frame)
    np.testing.assert_array_equal(back.wavenumbers, data.wavenumbers)
    assert back.labels.tolist() == data.labels.tolist()
    pd.testing.assert_frame_equal(back.metadata, data.metadata, check_column_type=False)


def test_auto_reader_recognises_a_wide_table(shared_data):
    from sensorbot.spectra.readers.wide_table import WideTableReader

    path = shared_data / "rampp" / "Microplasbial MP variants FW.CSV"
    assert isinstance(sniff_reader(path), WideTableReader)
    spectra = build(READER, "auto").read(path)
    assert len(spectra) == 64 and spectra[0].metadata["name"] == "PS V1"
