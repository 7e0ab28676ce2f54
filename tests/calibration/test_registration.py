"""Registration: the seed's Nelder-Mead similarity against the closed form, and the seed's tables."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sensorbot.calibration.registration import Similarity, similarity_from_parameters
from sensorbot.registry import REGISTRATION, ConfigError, build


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
    from sensorbot.calibration.registration import mean_registration_distance

    rng = np.random.default_rng(5)
    nm, um = build(REGISTRATION, {"name": "similarity_nm"}), build(REGISTRATION, {"name": "umeyama"})
    for _ in range(6):
        rot = Rotation.from_rotvec(rng.normal(size=3) * rng.uniform(0, 1.5)).as_matrix()
        base = rng.uniform(-500, 500, (7, 3))
        target = 1.02 * base @ rot.T + rng.uniform(-60, 60, 3) + rng.normal(0, 0.5, (7, 3))
        a, c = nm.register(base, target), um.register(base, target)

        def f(sim, base=base, target=target):
            x = np.r_[sim.translation, sim.euler_zyz, sim.scale]
            return mean_registration_distance(x, base, target)

        assert f(a) <= f(c) + 1e-9
