"""Minimum-change solutions, what the data determine, and the predicted model error (issue 16)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sensorbot.calibration.evaluation import pose_errors
from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.calibration.registration import umeyama
from sensorbot.calibration.simulation import add_joint_noise, fixed_point_protocol
from sensorbot.calibration.uncertainty import (
    configurations_per_point_for,
    intrinsic_model_error,
    predicted_model_error,
)
from sensorbot.registry import CALIBRATION, build
from tests.calibration.conftest import load_robot

# PUMA 560: the tip is the wrist centre, so rows 4-6 rotate the tool without moving the tip.
WRIST_ANGLES = [f"joint{i}.{f}" for i in (4, 5, 6) for f in ("alpha", "theta")]


@pytest.fixture(scope="module")
def puma() -> dict:
    true, initial = load_robot("puma560"), load_robot("puma560_perturbed")
    rng = np.random.default_rng(7)
    _, clean = fixed_point_protocol(true, rng, 8, 4)
    data = FixedPointData(q=add_joint_noise(true, clean.q, rng, 1e-3, 1.0), point=clean.point)
    return {"true": true, "initial": initial, "data": data, "q_eval": true.random_configurations(rng, 500)}


def calibrate(case: dict, **options):
    return build(CALIBRATION, {"name": "fixed_point_lm", **options}).calibrate(case["initial"], case["data"])


def test_undetermined_tool_orientation_stays_at_the_initial_model(puma) -> None:
    names = puma["initial"].parameter_names()
    wrist = [names.index(n) for n in WRIST_ANGLES]
    result = calibrate(puma)
    status = result.uncertainty.parameter_status()
    assert all(status[n] == "not determined" for n in WRIST_ANGLES)
    np.testing.assert_array_equal(result.robot.parameters.ravel()[wrist], puma["initial"].parameters.ravel()[wrist])
    assert all(n in result.excluded for n in WRIST_ANGLES)
    assert result.uncertainty.frame_status()["frame1"] == "determined"

    # The identifiable-subset fit moves the same angles along position-equivalent directions...
    subset = calibrate(puma, solution="identifiable_subset")
    moved = np.abs(subset.robot.parameters.ravel()[wrist] - puma["initial"].parameters.ravel()[wrist])
    assert moved.max() > 0.1
    # ...and the orientation gets worse than the initial model's, which minimum change avoids.
    target = puma["true"].positions(puma["q_eval"])

    def orientation(model) -> float:
        reg = umeyama(model.positions(puma["q_eval"]), target)
        return float(pose_errors(puma["true"], model, puma["q_eval"], reg).orientation_rad.mean())

    initial = float(pose_errors(puma["true"], puma["initial"], puma["q_eval"], None).orientation_rad.mean())
    assert orientation(result.robot) <= initial < orientation(subset.robot)
    # Position accuracy is kept: intrinsic error within noise of the subset fit's.
    assert intrinsic_model_error(puma["true"], result.robot, puma["q_eval"]) <= 1.5 * intrinsic_model_error(
        puma["true"], subset.robot, puma["q_eval"]
    )


@pytest.fixture(scope="module")
def ideal_like() -> dict:
    true, initial = load_robot("microscribe_g2x"), load_robot("microscribe_g2x_perturbed")
    rng = np.random.default_rng(3)
    _, data = fixed_point_protocol(true, rng, 5, 15)
    result = build(CALIBRATION, {"name": "fixed_point_lm"}).calibrate(initial, data)
    return {"true": true, "result": result, "q_eval": true.random_configurations(rng, 300)}


def test_noise_free_data_determine_every_direction_with_an_effect(ideal_like) -> None:
    result = ideal_like["result"]
    assert result.mean_deviation_after_mm < 1e-6
    assert intrinsic_model_error(ideal_like["true"], result.robot, ideal_like["q_eval"]) < 1e-4


def monte_carlo(name: str, points: int, per_point: int, draws: int, seed: int) -> tuple[float, float]:
    """Mean measured and mean predicted intrinsic error over noise draws of one protocol (mm)."""
    true, initial = load_robot(name), load_robot(f"{name}_perturbed")
    rng = np.random.default_rng(seed)
    _, clean = fixed_point_protocol(true, rng, points, per_point)
    q_eval = true.random_configurations(rng, 500)
    calibrator = build(CALIBRATION, {"name": "fixed_point_lm"})
    measured, predicted = [], []
    for _ in range(draws):
        data = FixedPointData(q=add_joint_noise(true, clean.q, rng, 1e-3, 1.0), point=clean.point)
        result = calibrator.calibrate(initial, data)
        measured.append(intrinsic_model_error(true, result.robot, q_eval))
        predicted.append(predicted_model_error(result.robot, q_eval, result.uncertainty.covariance))
    return float(np.mean(measured)), float(np.mean(predicted))


@pytest.mark.slow
def test_predicted_error_matches_a_monte_carlo_of_the_protocol() -> None:
    measured, predicted = monte_carlo("microscribe_g2x", 5, 8, draws=30, seed=11)
    assert measured == pytest.approx(predicted, rel=0.15)


def test_configurations_per_point_helper_reaches_the_target() -> None:
    true, initial = load_robot("microscribe_g2x"), load_robot("microscribe_g2x_perturbed")
    calibrator = build(CALIBRATION, {"name": "fixed_point_lm"})

    def predicted(per_point: int) -> float:
        rng = np.random.default_rng(5)
        _, clean = fixed_point_protocol(true, rng, 5, per_point)
        q_eval = true.random_configurations(rng, 500)
        data = FixedPointData(q=add_joint_noise(true, clean.q, rng, 1e-3, 1.0), point=clean.point)
        result = calibrator.calibrate(initial, data)
        return predicted_model_error(result.robot, q_eval, result.uncertainty.covariance)

    now = predicted(5)
    target = now / 2
    needed = configurations_per_point_for(target, now, 5)
    assert needed == 17  # 1 + 4 · 2²
    # The rule counts n − 1 configurations' worth per point; more distinct postures per point also
    # pin the weak directions better, so the rule is conservative: the prediction meets the target.
    assert 0.5 * target < predicted(needed) <= target
    with pytest.raises(ValueError, match="target_mm"):
        configurations_per_point_for(0.0, now, 5)


def test_predicted_error_is_the_gaussian_mean_norm() -> None:
    """A covariance on a single length that only translates the tip gives zero after the similarity."""
    robot = load_robot("microscribe_g2x")
    q = robot.random_configurations(np.random.default_rng(0), 200)
    cov = np.zeros((4 * robot.n_links, 4 * robot.n_links))
    cov[robot.parameter_names().index("joint1.d"), robot.parameter_names().index("joint1.d")] = 4.0
    assert predicted_model_error(robot, q, cov) < 1e-9
    k = robot.parameter_names().index("joint3.a")
    cov[k, k] = 1.0
    assert predicted_model_error(robot, q, cov) > 0.01


def test_noisy_experiment_logs_the_bound_beside_the_floor(run_experiment) -> None:
    metrics, out = run_experiment(
        "experiment=calibration_noisy",
        "robot=microscribe_g2x",
        "registration=umeyama",
        "task.n_evaluation_configurations=300",
        "task.target_intrinsic_error_mm=0.02",
    )
    for key in (
        "intrinsic_mean_position_error_mm",
        "predicted_intrinsic_position_error_mm",
        "floor_mean_position_error_mm",
    ):
        assert metrics[key] > 0
    assert 0.5 < metrics["intrinsic_to_predicted_ratio"] < 2.0
    assert metrics["configurations_per_point_for_target"] > 15
    assert "predicted intrinsic" in (out / "errors.tsv").read_text()


def test_prediction_ignores_directions_the_data_do_not_know_when_the_minimum_change_step_is_refused(
    run_experiment,
) -> None:
    """AESOP, seed 4: the minimum-change step is refused and the subset solution keeps a direction
    (joint3.d) the data barely see; its unbounded H⁻¹ made the prediction 5.1 mm against 0.15 mm measured."""
    metrics, out = run_experiment(
        "experiment=calibration_noisy", "robot=aesop1000", "seed=4", "task.n_evaluation_configurations=300"
    )
    assert "rejected" in json.loads((out / "calibration.json").read_text())["history"][-1]["stage"]
    assert 0.67 < metrics["intrinsic_to_predicted_ratio"] < 1.5


def test_joint_variant_registers_with_the_model_and_takes_the_shared_keys(run_experiment) -> None:
    common = ("experiment=calibration_noisy", "robot=microscribe_g2x", "task.n_evaluation_configurations=300")
    joint, _ = run_experiment(*common, "calibration=fixed_point_lm_joint", "calibration.length_bound_mm=40")
    seed, _ = run_experiment(*common, "calibration=fixed_point_lm")
    # The same data; the joint fit uses the registration readings as data, so it beats the seed
    # protocol's separate registration here (0.18 vs 0.22 mm at seed 3; the floor is 0.19 mm).
    assert joint["mean_position_error_mm"] < seed["mean_position_error_mm"]
    assert joint["mean_position_error_mm"] < 1.5 * joint["floor_mean_position_error_mm"]
    assert joint["predicted_intrinsic_position_error_mm"] > 0
    from sensorbot.registry import ConfigError

    with pytest.raises(ConfigError, match="length_bound"):
        run_experiment(*common, "calibration=fixed_point_lm_joint", "+calibration.length_bound=40")


@pytest.mark.parametrize("name", ["puma560", "microscribe_g2x"])
def test_orientation_parameter_jacobian_matches_finite_differences(name: str) -> None:
    from scipy.spatial.transform import Rotation

    robot = load_robot(name)
    q = robot.random_configurations(np.random.default_rng(1), 4)
    p0 = robot.parameters.ravel()
    jac = robot.orientation_parameter_jacobian(q)  # (n, frames, 3, P)
    step = 1e-6
    for k in range(len(p0)):
        plus, minus = p0.copy(), p0.copy()
        plus[k] += step
        minus[k] -= step
        r_plus = robot.frames(q, plus)[:, 1:-1, :3, :3]
        r_minus = robot.frames(q, minus)[:, 1:-1, :3, :3]
        # Spatial angular velocity: log(R+ R-ᵀ) / 2h, in the base frame.
        delta = Rotation.from_matrix((r_plus @ np.swapaxes(r_minus, -1, -2)).reshape(-1, 3, 3)).as_rotvec()
        np.testing.assert_allclose(jac[..., k].reshape(-1, 3), delta / (2 * step), atol=1e-6)
