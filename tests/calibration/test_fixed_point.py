"""Fixed-point calibration: the objective, identifiability, the cycle rule and the ideal simulation.

Issue acceptance: ideal simulation, both variants, all four robots, mean position error <= 0.001 mm
after registration (the seed's Tables 5.8/5.11/5.14/5.17 report 0.000 mm).
"""

from __future__ import annotations

import numpy as np
import pytest

from sensorbot.calibration.evaluation import mean_with_ci, pose_errors
from sensorbot.calibration.fixed_point import EffectiveListHistory, FixedPointData, deviations, mean_deviation
from sensorbot.calibration.fixed_point_lm import rotation_free_jacobian
from sensorbot.calibration.identifiability import effective_parameters_by_perturbation, identify_by_qr
from sensorbot.calibration.simulation import fixed_point_protocol
from sensorbot.experiments.simulated_calibration import SEED_PROTOCOLS
from sensorbot.registry import CALIBRATION, REGISTRATION, build
from tests.calibration.conftest import load_robot

ROBOTS = list(SEED_PROTOCOLS)


@pytest.fixture(scope="module")
def ideal_cases() -> dict:
    cases = {}
    for name, proto in SEED_PROTOCOLS.items():
        true = load_robot(name)
        rng = np.random.default_rng(2026)
        points, data = fixed_point_protocol(true, rng, proto["fixed_points"], proto["configurations_per_point"])
        cases[name] = {
            "true": true,
            "initial": load_robot(f"{name}_perturbed"),
            "points": points,
            "data": data,
            "q_reg": true.random_configurations(rng, 7),
            "q_eval": true.random_configurations(rng, 1000),
        }
    return cases


def test_mean_deviation_is_equation_5_11_by_hand() -> None:
    from sensorbot.kinematics.dh import DHRobot, Link

    robot = DHRobot(links=(Link("prismatic", 0.0, 0.0, 0.0, 0.0, (0.0, 10.0)),))
    data = FixedPointData(q=np.array([[1.0], [3.0], [5.0], [6.0]]), point=np.array([0, 0, 1, 1]))
    # point 0: tips z = 1, 3 -> estimate 2, deviations 1, 1; point 1: 5, 6 -> 5.5, deviations .5, .5
    assert mean_deviation(robot, data) == pytest.approx(0.75)
    np.testing.assert_allclose(deviations(robot, data)[:, 2], [-1, 1, -0.5, 0.5])


def test_generated_configurations_reach_their_fixed_points(ideal_cases) -> None:
    for case in ideal_cases.values():
        tips = case["true"].positions(case["data"].q)
        np.testing.assert_allclose(tips, case["points"][case["data"].point], atol=1e-6)
        assert np.all(case["true"].within_limits(case["data"].q))
        proto = SEED_PROTOCOLS[[k for k, v in ideal_cases.items() if v is case][0]]
        assert case["data"].n_configurations == proto["fixed_points"] * proto["configurations_per_point"]


def test_too_few_configurations_is_refused_before_calibrating(ideal_cases) -> None:
    case = ideal_cases["aesop1000"]
    few = case["data"].subset(np.isin(np.arange(case["data"].n_configurations), [0, 1, 15, 16, 30, 31]))
    for name in ("fixed_point_lm", "fixed_point_nm"):
        with pytest.raises(ValueError, match=r"Eq\. 5\.8"):
            build(CALIBRATION, {"name": name}).calibrate(case["initial"], few)


def test_base_rotation_and_translation_are_unidentifiable(ideal_cases) -> None:
    """§5.3.4.1: d1 and θ1 of a standard-DH revolute first joint have a uniform effect."""
    case = ideal_cases["puma560"]
    robot, data = case["initial"], case["data"]
    names = robot.parameter_names()
    effective = effective_parameters_by_perturbation(
        robot, data, np.ones(len(names), dtype=bool), 1000e3, np.pi / 3, 1e-9, 1e-7
    )
    assert not effective[names.index("joint1.theta")] and not effective[names.index("joint1.d")]
    jac = rotation_free_jacobian(robot, data, robot.parameters.ravel())
    ident = identify_by_qr(jac, np.ones(len(names), dtype=bool), np.where(robot.length_mask(), 1, 1e-3), 1e-9, 1e-6)
    assert ident.unidentifiable[names.index("joint1.theta")] and ident.unidentifiable[names.index("joint1.d")]


def test_cycle_rule_takes_the_intersection_since_the_repeat() -> None:
    h = EffectiveListHistory(["a", "b", "c"])
    assert h.update(["a", "b"]) == {"a", "b"}
    assert h.update(["a", "c", "d"]) == {"a", "c", "d"}
    # repeats the first list: intersection of the lists after it and the repeat -> {a}
    assert h.update(["a", "b", "c"]) == {"a"}
    assert h.update(["a"]) is None


def test_confidence_interval_is_student_t() -> None:
    from scipy import stats

    values = np.array([1.0, 2.0, 4.0, 7.0])
    mean, half = mean_with_ci(values)
    lo, hi = stats.t.interval(0.95, 3, loc=values.mean(), scale=stats.sem(values))
    assert mean == pytest.approx(3.5) and half == pytest.approx((hi - lo) / 2)


def ideal_error(case: dict, calibration: str) -> tuple[float, object]:
    result = build(CALIBRATION, {"name": calibration}).calibrate(case["initial"], case["data"])
    target = case["true"].positions(case["q_reg"])
    reg = build(REGISTRATION, {"name": "umeyama"}).register(result.robot.positions(case["q_reg"]), target)
    errors = pose_errors(case["true"], result.robot, case["q_eval"], reg)
    return float(errors.position_mm.mean()), result


@pytest.mark.parametrize("name", ROBOTS)
def test_ideal_simulation_lm_reaches_zero_error(ideal_cases, name: str) -> None:
    error, result = ideal_error(ideal_cases[name], "fixed_point_lm")
    assert error <= 0.001
    assert result.condition_number < 1e3  # the dependent parameters were removed
    initial = pose_errors(ideal_cases[name]["true"], ideal_cases[name]["initial"], ideal_cases[name]["q_eval"], None)
    assert initial.position_mm.mean() > 100.0  # seed: 277 / 128 / 129 / 148 mm before calibration


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_ideal_simulation_nm_reaches_zero_error(ideal_cases, name: str) -> None:
    error, result = ideal_error(ideal_cases[name], "fixed_point_nm")
    assert error <= 0.001
    assert "joint1.theta" not in result.calibrated  # rotating the whole arm about z0 is ineffective


def test_calibrators_declare_their_parameters() -> None:
    """Keyword-only parameters checked on construction; fixed_point_lm's (with the least-squares stop, declared
    once) are fixed_point_lm_joint's too; values stay as given, the defaults in use are read from properties."""
    from sensorbot.calibration.fixed_point_lm import FixedPointLM, LeastSquaresStop
    from sensorbot.calibration.fixed_point_lm_joint import FixedPointLMJoint
    from sensorbot.calibration.fixed_point_nm import FixedPointNM
    from sensorbot.calibration.point_contact_bh import PointContactBH
    from sensorbot.calibration.registration import NelderMeadRegistration

    with pytest.raises(TypeError):
        FixedPointLM(40.0)
    with pytest.raises(ValueError, match=r"^length_bound_mm: 0 is not a valid float > 0, mm"):
        FixedPointLMJoint(length_bound_mm=0)
    with pytest.raises(ValueError, match=r"^target_noise_mm: -1 is not a valid float >= 0, mm"):
        FixedPointLMJoint(target_noise_mm=-1)
    with pytest.raises(ValueError, match=r"^solution: 'best' is not a valid Literal\['minimum_change'"):
        FixedPointLM(solution="best")
    with pytest.raises(ValueError, match=r"^improvement_threshold: 1.0 is not a valid float >= 0 and < 1"):
        FixedPointNM(improvement_threshold=1.0)
    with pytest.raises(ValueError, match=r"^initial_step_mm: 0 is not a valid float > 0, mm"):
        NelderMeadRegistration(initial_step_mm=0)
    stop = {"ftol": 1e-15, "xtol": 1e-15, "gtol": 1e-15}
    assert FixedPointLMJoint(max_nfev=50).stop_options() == {**stop, "max_nfev": 50}
    calibrator = PointContactBH()
    assert isinstance(calibrator, LeastSquaresStop) and calibrator.stop_options() == {**stop, "max_nfev": 20000}
    assert calibrator.loop_closing is None and calibrator.excluded is None
    assert calibrator.loop_row == {"alpha": 3.6, "a": 737.0, "theta": 0.0, "d": 1594.0}
    assert calibrator.held == ["joint0.alpha", "joint0.theta", "joint2.d", "joint6.alpha"]
    assert calibrator.loop_closing_calibrated is None
    with pytest.raises(ValueError, match=r"^loop_closing: needs exactly alpha, a, theta, d .*missing \['alpha'"):
        PointContactBH(loop_closing={"a": 737.0, "theta": 0.0, "d": 1594.0})
