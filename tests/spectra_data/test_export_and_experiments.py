"""Wide export read back by pandas (as Excel/R would), and the library_import / library_query /
groups_setops experiments through RunContext, plus one end-to-end run of the app."""

import json

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from sensorbot.declared_defaults import load_option
from sensorbot.experiments.base import RunContext
from sensorbot.precheck import compose
from sensorbot.registry import DATASET, EXPERIMENT, build
from sensorbot.spectra.export import export_wide, read_wide
from sensorbot.spectra.groups import load_groups

from .conftest import REPO_ROOT


@pytest.fixture(scope="module")
def rampp():
    return build(DATASET, {"name": "rampp"}).load()


@pytest.mark.parametrize("suffix,sep", [("tsv", "\t"), ("csv", ",")])
def test_wide_export_reads_back_in_pandas(tmp_path, rampp, suffix, sep):
    data = rampp.subset(np.arange(0, 129, 10))
    path = export_wide(data, tmp_path / f"x.{suffix}")
    n_meta = 1 + (len(data.metadata.columns) - 1)  # label + fields except name
    numbers = pd.read_csv(path, sep=sep, skiprows=1 + n_meta, header=None)
    np.testing.assert_allclose(numbers.iloc[:, 0], data.wavenumbers, rtol=1e-9)
    np.testing.assert_allclose(numbers.iloc[:, 1:].to_numpy().T, data.intensities, rtol=1e-9)
    block = pd.read_csv(path, sep=sep, nrows=n_meta, index_col=0, dtype=str)
    assert block.loc["label"].tolist() == data.labels.tolist()
    assert block.loc["water"].tolist() == data.metadata["water"].tolist()
    assert block.columns.tolist() == data.metadata["name"].tolist()
    back = read_wide(path)
    np.testing.assert_allclose(back.intensities, data.intensities, rtol=1e-9)
    assert back.labels.tolist() == data.labels.tolist()


def test_plain_matrix_export(tmp_path, rampp):
    path = export_wide(rampp.subset([0, 1]), tmp_path / "m.txt", metadata_header=False)
    frame = pd.read_csv(path, sep="\t", index_col=0)
    assert frame.shape == (1600, 2)


def conf(name):
    """A group option as composed, or an experiment file's task (its declared defaults under its values)."""
    group, option = name.removesuffix(".yaml").split("/")
    if group == "experiment":
        return {"task": OmegaConf.to_container(compose([f"experiment={option}"]).task)}
    return load_option(REPO_ROOT / "conf" / name)


def run_experiment(tmp_path, task, dataset):
    cfg = OmegaConf.create({"task": task, "dataset": dataset, "seed": 0})
    ctx = RunContext(cfg=cfg, output_dir=tmp_path / "out")
    experiment = build(EXPERIMENT, cfg.task, where="task")
    return experiment.run(ctx), ctx


def test_import_then_query_experiments(tmp_path):
    url = str(tmp_path / "lib.db")
    task = {**conf("experiment/library_import.yaml")["task"], "url": url}
    metrics, _ = run_experiment(tmp_path, task, conf("dataset/rampp.yaml"))
    # RaMPP holds two sea-water spectra byte-identical to fresh-water ones (SW PS V1 = FW PS V3,
    # SW PA V1 = FW PA V2): the content hash finds them.
    assert metrics["n_spectra_input"] == 129 and metrics["n_duplicates"] == 2
    assert metrics["library_size"] == 127
    again, _ = run_experiment(tmp_path, task, conf("dataset/rampp.yaml"))
    assert again["n_spectra_imported"] == 0 and again["library_size"] == 127
    query = {**conf("dataset/library_query.yaml"), "url": url, "where": {"water": "SW", "label": ["PS", "PE"]}}
    task = {"name": "library_query", "group": "sw_ps_pe", "copy_to": "run"}
    metrics, ctx = run_experiment(tmp_path, task, query)
    data = build(DATASET, {"name": "rampp"}).load()
    first = ~pd.DataFrame(data.intensities).duplicated().to_numpy()  # the library keeps first occurrences
    expected = first & data.where(water="SW", label=["PS", "PE"])
    assert metrics["n_spectra"] == expected.sum() == 5
    matches = pd.read_csv(ctx.output_dir / "matches.tsv", sep="\t")
    assert matches["name"].tolist() == data.metadata["name"][expected].tolist()
    assert set(matches["water"]) == {"SW"}
    (group,) = load_groups(ctx.output_dir / "groups.yaml")  # checks that every copy exists
    assert group.name == "sw_ps_pe" and len(group) == expected.sum()
    assert all(f.startswith(str(ctx.output_dir / "spectra")) for f in group.files)


def test_groups_setops_experiment_from_subfolders(tmp_path, shared_data):
    task = conf("experiment/groups_setops.yaml")["task"]
    task["save_to"] = str(tmp_path / "saved.yaml")
    metrics, ctx = run_experiment(tmp_path, task, conf("dataset/text_folder.yaml"))
    previews = json.loads((ctx.output_dir / "previews.json").read_text())
    assert [p["name"] for p in previews][-1] == "empty_on_purpose" and previews[-1]["count"] == 0
    groups = {g.name: g for g in load_groups(tmp_path / "saved.yaml")}
    expected = groups["FNMT-B_BW785"].identities | groups["FNMT-B_BW785/twinning"].identities
    assert groups["FNMT-B_785_all"].identities == expected
    assert metrics["BW785_all_n_files"] == len(groups["FNMT-B_785_all"]) + len(groups["ICV_785_all"])
    assert metrics["n_groups"] == len(groups)


@pytest.mark.slow
def test_app_runs_library_import_end_to_end(sensorbot_app, tmp_path):
    result = sensorbot_app("experiment=library_import", f"task.url={tmp_path / 'e2e.db'}")
    assert result.returncode == 0, result.output[-2000:]
    assert result.metrics["n_spectra_imported"] == 127
