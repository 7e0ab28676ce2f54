"""raman_plots, raman_peaks and raman_discriminate composed from conf/ (Hydra) and run through RunContext;
the two done-checks end to end through the app and MLflow (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from sensorbot.experiments.base import RunContext
from sensorbot.registry import EXPERIMENT, ConfigError, build

CONF = Path(__file__).resolve().parents[2] / "conf"


def run(tmp_path: Path, *overrides: str) -> tuple[dict[str, float], Path]:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides))
    choices = {o.split("=", 1)[0]: o.split("=", 1)[1] for o in overrides if "=" in o and "." not in o.split("=")[0]}
    ctx = RunContext(cfg=cfg, output_dir=tmp_path, choices=choices, conf_dirs=(CONF,))
    experiment = build(EXPERIMENT, cfg.task, where="task")
    return experiment.run(ctx), tmp_path


def test_raman_plots_standard_figures_on_rampp(tmp_path: Path) -> None:
    metrics, out = run(
        tmp_path,
        "experiment=raman_plots",
        "dataset=rampp",
        "evaluator=rampp_water",
        "task.select={label: [PS, PE, PP, ABS]}",
        "peaks.method=least_squares",  # faster than the seed's Nelder-Mead; the figure is the same kind
    )
    manifest = json.loads((out / "figures" / "figures.json").read_text())
    expected = {
        "spectra",
        "group_means",
        "mean_difference",
        "pca_loadings",
        "lda_coefficients",
        "pca_scores",
        "lda_scores",
        "confusion_matrix",
        "pie_charts",
        "fitted_peaks",
        "peak_lookup",
    }
    assert set(manifest["figures"]) == expected
    assert set(manifest["skipped"]) == {"discriminating_regions"}  # four groups, none chosen
    assert "exactly two groups" in manifest["skipped"]["discriminating_regions"]
    for name in expected:
        for suffix in ("png", "svg"):
            assert (out / "figures" / f"{name}.{suffix}").stat().st_size > 1000
    assert metrics["n_figures"] == len(expected) and metrics["n_groups"] == 4
    assert set(manifest["colors"]) >= {"PS", "PE", "PP", "ABS"}


def test_raman_plots_with_preprocessing_and_chosen_groups(tmp_path: Path) -> None:
    metrics, out = run(
        tmp_path,
        "experiment=raman_plots",
        "dataset=rampp",
        "preprocess=default",
        "task.select={label: [PS, ABS], water: [FW]}",
        "plot=interpretation",
        "+plot.spectra={name: spectra, max_per_group: 1}",
        "discriminate.groups={PS: [PS], ABS: [ABS]}",
        "peaks.method=least_squares",
    )
    manifest = json.loads((out / "figures" / "figures.json").read_text())
    assert set(manifest["figures"]) == {"fitted_peaks", "peak_lookup", "discriminating_regions", "spectra"}
    assert manifest["skipped"] == {}
    assert metrics["n_preprocessing_failures"] == 0


def test_plot_config_mistakes_are_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="did you mean|Did you mean"):
        run(tmp_path, "experiment=raman_plots", "+plot.group_means.intervall=sem")
    with pytest.raises(ConfigError, match="unknown plot component"):
        run(tmp_path, "experiment=raman_plots", "+plot.x={name: histogramm}")


def test_raman_peaks_assigns_polymer_bands(tmp_path: Path) -> None:
    metrics, out = run(tmp_path, "experiment=raman_peaks", "task.select={label: [PS, PE]}", "peaks.method=both")
    peaks = pd.read_csv(out / "peaks.tsv", sep="\t", keep_default_na=False)
    assert set(peaks["spectrum"]) == {"PS", "PE"}
    assert set(peaks["method"]) == {"nelder_mead", "least_squares"}
    ps = peaks[(peaks["spectrum"] == "PS") & (peaks["method"] == "least_squares")]
    ring = ps.loc[(ps["centre_cm"] - 1001.4).abs().idxmin()]
    # RaMPP's axis puts the PS ring band at ~995.6 cm^-1 (the raw data peak there, ~5.8 below ASTM's 1001.4):
    # the fit follows the data, the lookup tolerance (8 cm^-1) still assigns polystyrene
    assert abs(ring["centre_cm"] - 1001.4) < 8 and "polystyrene" in ring["components"]
    assert (out / "figures" / "fitted_peaks_PS.png").is_file() and (out / "figures" / "fitted_peaks_PE.svg").is_file()
    assert (out / "candidates.tsv").stat().st_size > 0
    assert metrics["n_peaks"] == len(peaks) and metrics["n_peaks_assigned"] > 0
    assert metrics["max_centre_difference_cm"] < 2.0
    assert 0 < metrics["median_r2"] <= 1


def test_raman_discriminate_on_rampp_groups(tmp_path: Path) -> None:
    metrics, out = run(
        tmp_path,
        "experiment=raman_discriminate",
        "dataset=rampp",
        "discriminate.groups={PS: [PS], PE: [PE]}",
        "bands.categories=null",
    )
    regions = pd.read_csv(out / "regions.tsv", sep="\t")
    assert metrics["n_regions"] == len(regions) > 0
    assert metrics["n_spectra_group_a"] == 10 and metrics["n_spectra_group_b"] == 7
    coefficients = pd.read_csv(out / "coefficients.tsv", sep="\t")
    assert np.isclose(np.abs(coefficients["coefficient"]).max(), metrics["max_abs_coefficient"])
    assert (out / "figures" / "discriminating_regions.png").is_file()
    with pytest.raises(ConfigError, match="exactly two groups"):
        run(tmp_path / "x", "experiment=raman_discriminate", "dataset=rampp", "discriminate.groups=null")


@pytest.mark.slow
def test_done_raman_plots_rampp_in_mlflow(sensorbot_app) -> None:
    result = sensorbot_app("experiment=raman_plots", "dataset=rampp")
    assert result.returncode == 0, result.output[-3000:]
    artifacts = {Path(a.path).name for a in result.client().list_artifacts(result.run_id, "figures")}
    for name in ("group_means", "lda_scores", "pie_charts", "confusion_matrix", "fitted_peaks", "peak_lookup"):
        assert {f"{name}.png", f"{name}.svg"} <= artifacts
    assert result.metrics["n_figures"] >= 11


@pytest.mark.slow
def test_done_raman_discriminate_mouse_colon_in_mlflow(sensorbot_app, shared_data) -> None:
    result = sensorbot_app("experiment=raman_discriminate", "dataset=mouse_colon")
    assert result.returncode == 0, result.output[-3000:]
    artifacts = {Path(a.path).name for a in result.client().list_artifacts(result.run_id, "figures")}
    assert {"discriminating_regions.png", "group_means.png", "mean_difference.png"} <= artifacts
    # the two labels after relabelling, in sorted order: abnormal (adenoma 196 + carcinoma 63) = 0, normal = 1
    assert result.metrics["n_spectra_group_a"] == 259 and result.metrics["n_spectra_group_b"] == 397
    assert result.metrics["n_regions"] >= 1 and result.metrics["n_significant_peaks"] >= 1
    table = pd.read_csv(result.output_dir / "significant_peaks.tsv", sep="\t", keep_default_na=False)
    # the phenylalanine ring band (~1004 cm^-1) is among the discriminating peaks of the tissue
    pairs = zip(table["centre_cm"], table["components"], strict=True)
    assert any(abs(c - 1004) < 4 and "phenylalanine" in comp for c, comp in pairs)
