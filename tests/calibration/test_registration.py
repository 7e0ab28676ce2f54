"""Registration: the seed's Nelder-Mead similarity against the closed form, and the seed's tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from sensorbot.calibration.registration import Similarity, mean_distance, similarity_from_parameters
from sensorbot.registry import REGISTRATION, ROBOT_MODEL, ConfigError, build

CONF = Path(__file__).resolve().parents[2] / "conf"


def known_similarity(rng: np.random.Generator) -> Similarity:
    return Similarity(
        rotation=Rotation.random(random_state=rng.integers(1 << 31)).as_matrix(),
        translation=rng.uniform(-60, 60, 3),
        scale=float(rng.uniform(0.95, 1.05)),
    )


def test_umeyama_recovers_a_known_similarity(rng) -> None:
    truth = known_similarity(rng)
    base = rng.uniform(-500, 500, (7, 3))
    est = build(REGISTRATION, {"name": "umeyama"}).register(base, truth.apply(base))
    np.testing.assert_allclose(est.rotation, truth.rotation, atol=1e-12)
    np.testing.assert_allclose(est.translation, truth.translation, atol=1e-9)
    assert est.scale == pytest.approx(truth.scale, abs=1e-12)


def test_umeyama_rotation_matches_kabsch_of_scipy(rng) -> None:
    base = rng.uniform(-500, 500, (9, 3))
    target = base @ Rotation.random(random_state=3).as_matrix().T + rng.normal(0, 1.0, (9, 3))
    est = build(REGISTRATION, {"name": "umeyama"}).register(base, target)
    # With scale free the optimal rotation is still the Kabsch rotation of the centred sets.
    kabsch, _ = Rotation.align_vectors(target - target.mean(0), base - base.mean(0))
    np.testing.assert_allclose(est.rotation, kabsch.as_matrix(), atol=1e-9)


def test_nelder_mead_equals_closed_form_on_noise_free_points(rng) -> None:
    """Issue acceptance: registration NM equals the closed form to 1e-6 mm on noise-free points."""
    truth = known_similarity(rng)
    base = rng.uniform(-500, 500, (7, 3))
    target = truth.apply(base)
    nm = build(REGISTRATION, {"name": "similarity_nm"}).register(base, target)
    closed = build(REGISTRATION, {"name": "umeyama"}).register(base, target)
    probe = rng.uniform(-800, 800, (200, 3))
    assert np.max(np.linalg.norm(nm.apply(probe) - closed.apply(probe), axis=1)) < 1e-6


def test_parameters_report_the_overall_changes_like_table_5_7() -> None:
    """Table 5.7 (AESOP, ideal): (-4.900, -0.993, 52.750) mm, (-2.6249, 0, 3.0249) rad, s = 1."""
    sim = similarity_from_parameters(np.array([-4.900, -0.993, 52.750, -2.6249, 0.0, 3.0249, 1.0]))
    params = sim.parameters()
    # The printed components are rounded to 0.001 mm, so the norm agrees to about that.
    assert params["change_in_position_mm"] == pytest.approx(52.987, abs=1e-3)
    assert params["change_in_orientation_rad"] == pytest.approx(0.4000, abs=5e-5)
    # Table 5.10 (MicroScribe): 9.559 mm and 0.2235 rad
    sim = similarity_from_parameters(np.array([-4.946, -1.003, 8.118, 1.7708, 0.1000, -1.5708, 1.0094]))
    assert sim.parameters()["change_in_position_mm"] == pytest.approx(9.559, abs=1e-3)
    assert sim.parameters()["change_in_orientation_rad"] == pytest.approx(0.2235, abs=5e-4)


@pytest.mark.parametrize("name", ["umeyama", "similarity_nm"])
def test_too_few_or_collinear_points_are_refused(name: str) -> None:
    reg = build(REGISTRATION, {"name": name})
    with pytest.raises(ValueError, match="at least three"):
        reg.register(np.zeros((2, 3)), np.zeros((2, 3)))
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="collinear"):
        reg.register(line, line)


def test_unknown_registration_name_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="did you mean|Did you mean"):
        build(REGISTRATION, {"name": "umeyamma"}, source="conf/registration/x.yaml")


def test_nelder_mead_minimises_the_mean_distance_at_least_as_well_as_the_closed_form() -> None:
    """On noisy points NM (mean distance, Eq. 5.14) never ends above the least-squares solution's value."""
    rng = np.random.default_rng(5)
    nm, um = build(REGISTRATION, {"name": "similarity_nm"}), build(REGISTRATION, {"name": "umeyama"})
    for _ in range(6):
        rot = Rotation.from_rotvec(rng.normal(size=3) * rng.uniform(0, 1.5)).as_matrix()
        base = rng.uniform(-500, 500, (7, 3))
        target = 1.02 * base @ rot.T + rng.uniform(-60, 60, 3) + rng.normal(0, 0.5, (7, 3))
        a, c = nm.register(base, target), um.register(base, target)

        def f(sim, base=base, target=target):
            # Through the seed's seven parameters, as Eq. 5.14 is written.
            x = np.r_[sim.translation, sim.euler_zyz, sim.scale]
            return mean_distance(similarity_from_parameters(x), base, target)

        assert f(a) <= f(c) + 1e-9


def test_nelder_mead_ends_at_a_minimum_for_a_model_already_in_the_target_frame() -> None:
    """The floor's case: noisy AESOP readings of the true model, so the answer is near the identity.

    A simplex started at the identity in z-y'-z'' angles sits at the gimbal lock and stalled up to
    0.14 mm above the minimum on these points; no step of any of the seven parameters may lower
    the mean distance of the result.
    """
    robot = build(ROBOT_MODEL, yaml.safe_load((CONF / "robot" / "aesop1000.yaml").read_text())).robot
    nm = build(REGISTRATION, {"name": "similarity_nm"})

    for seed in (4, 25, 28):
        rng = np.random.default_rng(seed)
        q = robot.random_configurations(rng, 7)
        target = robot.positions(q)
        base = robot.positions(q + rng.uniform(-1, 1, q.shape) * robot.joint_noise_scale(1e-3, 1.0))
        sim = nm.register(base, target)
        best = mean_distance(sim, base, target)
        for k in range(7):
            for step in (-1.0, 1.0):
                t, rot, scale = sim.translation.copy(), sim.rotation, sim.scale
                if k < 3:
                    t[k] += step * 1e-3
                elif k < 6:
                    rot = Rotation.from_rotvec(np.eye(3)[k - 3] * step * 1e-5).as_matrix() @ rot
                else:
                    scale *= 1 + step * 1e-5
                moved = Similarity(rotation=rot, translation=t, scale=scale)
                assert mean_distance(moved, base, target) >= best - 1e-9, (seed, k, step)
