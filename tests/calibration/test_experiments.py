"""The calibration experiments run through their configs: metrics, artifacts and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorbot.registry import ROBOT_MODEL, ConfigError, build
from tests.calibration.conftest import load_robot

NOISY = "conf/experiment/calibration_noisy.yaml"


def test_noisy_puma_lm_logs_metrics_floor_and_a_loadable_model(run_experiment) -> None:
    metrics, out = run_experiment("experiment=calibration_noisy", "robot=puma560", "registration=umeyama")
    for key in (
        "mean_position_error_mm",
        "mean_position_error_ci95_mm",
        "initial_mean_position_error_mm",
        "floor_mean_position_error_mm",
        "position_error_ratio_to_floor",
        "mean_orientation_error_rad",
        "registration_scale",
        "registration_change_in_position_mm",
    ):
        assert np.isfinite(metrics[key]), key
    assert metrics["initial_mean_position_error_mm"] > 100  # seed Table 5.26: 129 mm
    assert metrics["mean_position_error_mm"] < 0.8  # seed: 0.520 mm
    assert 0.5 < metrics["position_error_ratio_to_floor"] < 2.0
    assert metrics["mean_position_error_ci95_mm"] < 0.1 * metrics["mean_position_error_mm"]
    for name in ("calibration.json", "registration.json", "dh_parameters.tsv", "errors.tsv"):
        assert (out / name).is_file()
    assert (out / "figures" / "position_errors.png").is_file()
    # The calibrated model is a robot YAML: loadable and identical in kinematics.
    calibrated = build(ROBOT_MODEL, {"name": "dh_file", "path": str(out / "calibrated_robot.yaml")}).robot
    assert calibrated.n_links == 6 and calibrated.convention == "standard"
    q = calibrated.random_configurations(np.random.default_rng(0), 5)
    assert np.all(np.isfinite(calibrated.positions(q)))


@pytest.mark.parametrize("robot", ["stanford_arm", "aesop1000"])
def test_ideal_calibration_reaches_zero_error_and_says_what_orientation_is_free(run_experiment, robot: str) -> None:
    metrics, out = run_experiment("experiment=calibration_ideal", f"robot={robot}", "registration=umeyama")
    assert metrics["mean_position_error_mm"] <= 0.001
    assert metrics["floor_mean_position_error_mm"] <= 1e-6
    # A ratio to a floor of rounding noise means nothing: NaN, not a large number.
    assert np.isnan(metrics["position_error_ratio_to_floor"])
    # Noise-free residuals predict no model error, whatever noise the protocol assumes.
    assert metrics["predicted_intrinsic_position_error_observed_noise_mm"] <= 0.001
    # The closing comment follows the calibration's own determination report (fixed_point_lm's uncertainty),
    # and on noise-free data an orientation it calls determined is recovered.
    comment = (out / "errors.tsv").read_text().splitlines()[-1]
    free = metrics["n_frames_orientation_not_determined"] + metrics["n_frames_orientation_partly_determined"]
    if free > 0:
        assert comment.startswith("# orientation: not determined by the fixed-point data for "), comment
    else:
        assert comment == "# orientation: determined by the fixed-point data for every frame"
        assert metrics["mean_orientation_error_rad"] <= 1e-3
    if metrics["mean_orientation_error_rad"] > 1e-3:
        assert free > 0, "an orientation error remains on exact data, so some frame's orientation is free"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("+task.configurations_per_point=2", "Eq. 5.8"),
        (
            "task.n_registration_points=2",
            "task.n_registration_points (in conf/experiment/calibration_noisy.yaml): 2 is not a valid int >= 3",
        ),
        ("+task.fixed_points_mm=[[5000.0,0.0,0.0],[0.0,5000.0,0.0]]", "fixed_points_mm[0]"),
        ("robot@initial_robot=stanford_arm_perturbed", "does not have the structure"),
    ],
)
def test_bad_input_is_refused_before_calibrating(run_experiment, override: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        run_experiment("experiment=calibration_noisy", "robot=puma560", "+task.fixed_points=2", override)
    assert message in str(err.value)


def test_point_contact_demo_reproduces_the_seed_finding(run_experiment) -> None:
    """Tables 5.1–5.3: zero closed-loop error, wrong d1/θ1/d0/a0, wrong open-loop positions."""
    metrics, out = run_experiment("experiment=point_contact_demo")
    assert metrics["closed_loop_mean_error_true_mm"] < 1e-6
    assert metrics["closed_loop_mean_error_calibrated_mm"] < 1e-6
    assert metrics["open_loop_mean_discrepancy_mm"] > 1.0
    assert abs(metrics["d1_error_mm"]) > 1.0 and abs(metrics["theta1_error_rad"]) > 1e-3
    assert metrics["max_other_parameter_error"] < 1e-6  # every other parameter is recovered
    # The seed's Table 5.1 values give its Table 5.3 (joint values printed to 4 decimals: ~0.1 mm).
    assert metrics["seed_table_5_3_true_max_error_mm"] < 0.15
    assert metrics["seed_table_5_3_calibrated_max_error_mm"] < 0.15
    for name in ("table_5_1.tsv", "table_5_2.tsv", "table_5_3.tsv"):
        assert (out / name).is_file()


def test_real_loo_on_the_example_data(run_experiment) -> None:
    metrics, out = run_experiment("experiment=calibration_real_loo")
    assert metrics["calibrated_average_mean_deviation_mm"] < 0.5 * metrics["initial_average_mean_deviation_mm"]
    per_point = [k for k in metrics if k.startswith("point_") and k.endswith("_calibrated_mean_deviation_mm")]
    assert len(per_point) == 5
    assert (out / "leave_one_out.tsv").read_text().count("\n") == 7
    assert (out / "figures" / "mean_deviation_per_point.png").is_file()


def test_real_loo_bad_csv_names_file_and_row(run_experiment, tmp_path: Path) -> None:
    bad = tmp_path / "degrees.csv"
    bad.write_text("# joint angles in degrees by mistake\npoint,q1,q2,q3,q4,q5\nA,10,20,30,40,50\nA,1,2,3,4,5\n")
    with pytest.raises(ConfigError, match=r"degrees\.csv: row 1, q1 = 10\.0 is outside the joint limits"):
        run_experiment("experiment=calibration_real_loo", f"task.data_path={bad}")
    wrong = tmp_path / "columns.csv"
    wrong.write_text("point,q1,q2\nA,0,0\n")
    with pytest.raises(ConfigError, match="needs \\['point', 'q1', 'q2', 'q3', 'q4', 'q5'\\]"):
        run_experiment("experiment=calibration_real_loo", f"task.data_path={wrong}")


def test_app_runs_the_noisy_experiment_end_to_end(sensorbot_app) -> None:
    result = sensorbot_app("experiment=calibration_noisy", "robot=microscribe_g2x", "registration=umeyama")
    assert result.returncode == 0, result.output[-3000:]
    assert result.metrics["floor_mean_position_error_mm"] > 0
    assert result.metrics["mean_position_error_mm"] < 0.5  # seed Table 5.23: 0.308 mm
    assert load_robot("microscribe_g2x").n_dof == 5


def test_a_logged_calibrated_model_is_usable_as_robot_file(run_experiment, tmp_path: Path) -> None:
    from tests.calibration.conftest import compose_and_run

    _, out = compose_and_run(tmp_path / "first", "experiment=calibration_real_loo")
    model = out / "models" / "without_P1.yaml"
    metrics, _ = compose_and_run(
        tmp_path / "second", "experiment=calibration_real_loo", "robot=file", f"robot.path={model}"
    )
    assert metrics["initial_average_mean_deviation_mm"] < 0.5  # the calibrated model is the new initial model
