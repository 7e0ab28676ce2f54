"""The embedded RaMPP dataset: 129 x 1600, 11 polymers, identical to the shared copy."""

import numpy as np
import pandas as pd
import pytest

from sensorbot.experiments.base import RunContext
from sensorbot.precheck import compose
from sensorbot.registry import DATASET, EXPERIMENT, ConfigError, build


def test_embedded_rampp_counts_labels_and_water():
    data = build(DATASET, {"name": "rampp", "path": None}).load()
    assert data.intensities.shape == (129, 1600)
    assert len(data.classes) == 11
    assert data.metadata["water"].value_counts().to_dict() == {"FW": 64, "SW": 54, "ref": 11}
    assert {"source", "name"} <= set(data.metadata.columns)
    assert data.wavenumbers[0] == pytest.approx(-26.96249) and data.wavenumbers[-1] == pytest.approx(3681.31383)


def test_embedded_copy_equals_shared_data_read_by_pandas(shared_data):
    data = build(DATASET, {"name": "rampp", "path": str(shared_data / "rampp")}).load()
    sw = data.subset(data.where(water="SW"))
    frame = pd.read_csv(shared_data / "rampp" / "Microplasbial MP variants SW.CSV", sep=";").dropna(axis=1, how="all")
    np.testing.assert_array_equal(sw.intensities, frame.iloc[:, 1:].to_numpy().T)
    assert sw.labels.tolist() == [c.strip().split(" ")[0] for c in frame.columns[1:]]


def test_missing_path_is_a_config_error_naming_key_and_path():
    with pytest.raises(ConfigError, match=r"dataset \(in conf/dataset/rampp.yaml\).*no/such/folder"):
        build(
            DATASET,
            {"name": "rampp", "path": "no/such/folder"},
            where="dataset",
            source="conf/dataset/rampp.yaml",
        )


@pytest.mark.parametrize(("preprocess", "wrong"), [("polyene_excluded", 0), ("snv", 1)])
def test_sea_water_classifies_once_the_biofilm_polyene_bands_are_excluded(tmp_path, preprocess, wrong):
    # the experiment's pipeline excludes the polyene bands; with SNV alone LDA takes sea-water PP V4, whose
    # strongest bands are its biofilm's (1124 and 1500 cm^-1), for polystyrene
    cfg = compose(["experiment=raman_evaluate_rampp", "classifier=lda", f"preprocess={preprocess}"])
    if preprocess == "polyene_excluded":
        assert cfg.preprocess == compose(["experiment=raman_evaluate_rampp"]).preprocess
    ctx = RunContext(cfg=cfg, output_dir=tmp_path)
    metrics = build(EXPERIMENT, cfg.task, where="task").run(ctx)
    assert metrics["n_spectra_tested"] == 54
    assert round((1 - metrics["accuracy"]) * 54) == wrong
    assert metrics["accuracy.PP"] == (1.0 if wrong == 0 else 0.8)
