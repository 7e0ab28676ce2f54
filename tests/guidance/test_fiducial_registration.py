"""Fiducial registration against scikit-surgerycore (Arun's SVD and Fitzpatrick's error formulas)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from sksurgerycore.algorithms.errors import compute_fre, compute_tre_from_fle
from sksurgerycore.algorithms.procrustes import orthogonal_procrustes

from sensorbot.guidance.fiducial import (
    FiducialRegistration,
    fit_fiducials,
    pivot_calibration,
)
from sensorbot.registry import REGISTRATION, build

# Seven fiducials spread over a skull-sized volume (mm), as in the seed's phantom.
SKULL = np.array(
    [[60, 0, 0], [-60, 5, 0], [0, 75, 10], [0, -70, 5], [40, 40, 70], [-40, 35, 75], [0, -30, 90]], dtype=float
)
TRUE = np.eye(4)
TRUE[:3, :3] = Rotation.from_euler("zyx", [2.4, -0.7, 0.9]).as_matrix()
TRUE[:3, 3] = [310.0, -120.0, 85.0]


def _touched(rng, fle_mm=0.3):
    """Arm-space positions of the fiducials (moving), with localisation noise."""
    inverse = np.linalg.inv(TRUE)
    arm = SKULL @ inverse[:3, :3].T + inverse[:3, 3]
    return arm + rng.normal(0, fle_mm / np.sqrt(3), arm.shape)


@pytest.mark.parametrize("method", ["closed_form", "lm"])
def test_rigid_fit_matches_orthogonal_procrustes(method):
    moving = _touched(np.random.default_rng(0))
    fit = fit_fiducials(moving, SKULL, method=method)
    rotation, translation, fre = orthogonal_procrustes(SKULL, moving)
    np.testing.assert_allclose(fit.rotation, rotation, atol=1e-7)
    np.testing.assert_allclose(fit.translation, translation.ravel(), atol=1e-5)
    assert fit.fre_rms_mm == pytest.approx(fre, rel=1e-6)
    assert fit.fre_rms_mm == pytest.approx(compute_fre(SKULL, moving, rotation, translation), rel=1e-6)
    mapped = moving @ rotation.T + translation.ravel()
    np.testing.assert_allclose(fit.fre_per_fiducial_mm, np.linalg.norm(mapped - SKULL, axis=1), atol=1e-5)


def test_tre_matches_fitzpatrick_in_sksurgerycore_on_principal_axes():
    # sksurgerycore's compute_tre_from_fle takes the *rows* of numpy's eigenvector matrix as the
    # principal axes (numpy returns them as columns); the two agree when the fiducials' principal
    # axes are the coordinate axes, so the library is an oracle for this configuration only.
    fiducials = np.array(
        [[60, 0, 0], [-60, 0, 0], [0, 75, 0], [0, -75, 0], [0, 0, 45], [0, 0, -45], [0, 0, 0]], dtype=float
    )
    fit = fit_fiducials(fiducials + [[0.1, 0, 0]] + np.eye(7, 3) * 0.2, fiducials)
    targets = np.array([[0, 0, 40], [20, -10, 60], [150, 100, -50]], dtype=float)
    expected = [np.sqrt(compute_tre_from_fle(fiducials, 0.25, t[None])) for t in targets]
    np.testing.assert_allclose(fit.tre_mm(targets, fle_rms_mm=0.5), expected, rtol=1e-9)


def test_tre_matches_a_simulation_of_noisy_registrations():
    fle = 0.5
    targets = np.array([[0, 0, 40], [20, -10, 60], [150, 100, -50]], dtype=float)
    predicted = fit_fiducials(SKULL, SKULL).tre_mm(targets, fle_rms_mm=fle)
    rng = np.random.default_rng(2)
    errors = []
    for _ in range(1500):
        noisy = SKULL + rng.normal(0, fle / np.sqrt(3), SKULL.shape)
        trial = fit_fiducials(SKULL, noisy)
        errors.append(np.linalg.norm(trial.apply(targets) - targets, axis=1))
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    np.testing.assert_allclose(predicted, rms, rtol=0.05)


def test_fle_estimated_from_fre():
    fit = fit_fiducials(_touched(np.random.default_rng(1)), SKULL)
    n = len(SKULL)
    assert fit.expected_fle_squared() == pytest.approx(n / (n - 2) * fit.fre_rms_mm**2)
    assert fit.tre_mm(SKULL[:1])[0] == pytest.approx(fit.tre_mm(SKULL[:1], np.sqrt(fit.expected_fle_squared()))[0])


def test_similarity_fit_recovers_scale_and_lm_agrees_with_closed_form():
    moving = _touched(np.random.default_rng(3), fle_mm=0.05) / 1.04
    closed = fit_fiducials(moving, SKULL, method="closed_form", scale=True)
    lm = fit_fiducials(moving, SKULL, method="lm", scale=True)
    assert closed.scale == pytest.approx(1.04, rel=2e-3)
    np.testing.assert_allclose(lm.matrix, closed.matrix, atol=1e-6)
    rigid = fit_fiducials(moving, SKULL)
    assert closed.fre_rms_mm < rigid.fre_rms_mm


def test_outlier_flagged_and_refit_without_it():
    moving = _touched(np.random.default_rng(4))
    registration = build(REGISTRATION, {"name": "fiducial", "method": "lm"})
    clean = registration.fit(moving, SKULL)
    assert clean.outliers.size == 0
    moving[3] += [8.0, -6.0, 3.0]
    fit = registration.fit(moving, SKULL)
    assert fit.outliers.tolist() == [3]
    assert fit.fre_rms_mm < 0.6
    assert fit.fre_per_fiducial_mm[3] > 8
    reference = fit_fiducials(np.delete(moving, 3, 0), np.delete(SKULL, 3, 0))
    np.testing.assert_allclose(fit.matrix, reference.matrix, atol=1e-6)


def test_registration_needs_three_fiducials():
    with pytest.raises(ValueError, match="at least 3"):
        FiducialRegistration().fit(SKULL[:2], SKULL[:2])


def test_pivot_calibration_recovers_tip_and_pivot():
    rng = np.random.default_rng(5)
    tip = np.array([-14.2875, 0.0, -268.2875])
    pivot = np.array([100.0, -50.0, -1200.0])
    rotations = Rotation.from_rotvec(rng.normal(0, 0.5, (40, 3)))
    poses = np.tile(np.eye(4), (40, 1, 1))
    poses[:, :3, :3] = rotations.as_matrix()
    poses[:, :3, 3] = pivot - rotations.apply(tip)
    exact = pivot_calibration(poses)
    np.testing.assert_allclose(exact.tip_offset_mm, tip, atol=1e-8)
    np.testing.assert_allclose(exact.pivot_mm, pivot, atol=1e-8)
    assert exact.rms_mm < 1e-8
    poses[:, :3, 3] += rng.normal(0, 0.2, (40, 3))
    noisy = pivot_calibration(poses)
    np.testing.assert_allclose(noisy.tip_offset_mm, tip, atol=1.0)
    assert 0.1 < noisy.rms_mm < 0.5


def test_registration_parameters_are_checked_on_construction():
    with pytest.raises(ValueError, match=r"^outlier_factor: 1.0 is not a valid float > 1"):
        FiducialRegistration(outlier_factor=1.0)
    with pytest.raises(ValueError, match=r"^method: 'svd' is not a valid Literal\['closed_form', 'lm'\]"):
        FiducialRegistration(method="svd")
    with pytest.raises(TypeError):
        FiducialRegistration("lm")
