"""Registration of a (calibrated) robot to a target frame: translation, rotation and scale.

The transform is ``p_t = R(φ, θ, ψ) · s · p_b + Δ`` (seed Eq. 5.15–5.17, z-y'-z'' Euler angles of
Eq. 2.6). Two registered ``registration`` components:

- ``similarity_nm`` — the seed's algorithm (§5.4.6): Nelder–Mead on the mean distance between the
  transformed base points and the target points (Eq. 5.14, 5.18), restarted from its own result
  until it no longer improves. It starts from the closed-form solution and searches rotation
  increments as a rotation vector (the reported parameters are still the seed's z-y'-z'' angles):
  started at the identity in Euler angles, the simplex sits at the gimbal lock θ = 0 and can stall
  a few per cent above the minimum, which also favours a model that is already in the target
  frame (the true model of the floor) over one that is not.
- ``umeyama`` — the closed-form least-squares similarity (Umeyama 1991).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Annotated

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from sensorbot.kinematics.dh import DHRobot, euler_zyz_to_matrix
from sensorbot.registry import REGISTRATION
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared


@dataclass(frozen=True)
class Similarity:
    """A similarity transform ``p ↦ s R p + t`` (mm, rad) and the seed's summary of it."""

    rotation: np.ndarray
    translation: np.ndarray
    scale: float

    def apply(self, points: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(points) @ self.rotation.T + self.translation

    def apply_rotation(self, rotations: np.ndarray) -> np.ndarray:
        return self.rotation @ rotations

    @property
    def euler_zyz(self) -> np.ndarray:
        """z-y'-z'' angles (rad); at θ = 0 (gimbal lock, common here) ψ is reported as 0."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            return Rotation.from_matrix(self.rotation).as_euler("ZYZ")

    def parameters(self) -> dict[str, float]:
        """The seven registration parameters of seed Tables 5.7/5.10 plus the overall changes."""
        phi, theta, psi = self.euler_zyz
        return {
            "dx_mm": float(self.translation[0]),
            "dy_mm": float(self.translation[1]),
            "dz_mm": float(self.translation[2]),
            "phi_rad": float(phi),
            "theta_rad": float(theta),
            "psi_rad": float(psi),
            "scale": float(self.scale),
            "change_in_position_mm": float(np.linalg.norm(self.translation)),
            "change_in_orientation_rad": float(Rotation.from_matrix(self.rotation).magnitude()),
        }

    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = self.scale * self.rotation
        out[:3, 3] = self.translation
        return out


@dataclass(frozen=True)
class RegistrationReadings:
    """Joint readings ``q`` (n, n_dof; rad / mm) at fiducials with target-frame coordinates ``target`` (n, 3; mm)."""

    q: np.ndarray
    target: np.ndarray


def registered_robot(robot: DHRobot, similarity: Similarity) -> DHRobot:
    """``robot`` expressed in the target frame: the similarity folded into the model.

    Tips of the result are ``s R p + t``. The scale multiplies every length (DH lengths, base and
    tool offsets); a robot with a prismatic joint keeps its lengths (its joint readings set the
    scale, so ``s`` should be ≈ 1 and folding it would rescale the readings too).
    """
    from sensorbot.calibration.fixed_point import scale_lengths

    scaled = robot if "prismatic" in robot.joint_types else scale_lengths(robot, similarity.scale)
    frame = np.eye(4)
    frame[:3, :3] = similarity.rotation
    frame[:3, 3] = similarity.translation
    return replace(scaled, base=frame @ scaled.base)


def check_registration_points(base: np.ndarray, target: np.ndarray, tolerance_mm: float = 1e-6) -> None:
    """At least three corresponding, non-collinear points (seed §5.4.2), else a clear error."""
    base, target = np.asarray(base, dtype=float), np.asarray(target, dtype=float)
    if base.ndim != 2 or base.shape[1] != 3 or base.shape != target.shape:
        raise ValueError(
            f"registration points: expected two (n, 3) arrays of equal shape, got {base.shape} and {target.shape}"
        )
    if len(base) < 3:
        raise ValueError(f"registration points: {len(base)} given; at least three are needed (seven unknowns)")
    for label, pts in (("robot-base", base), ("target", target)):
        centred = pts - pts.mean(axis=0)
        s = np.linalg.svd(centred, compute_uv=False)
        if s[1] <= tolerance_mm:
            raise ValueError(
                f"registration points: the {label} points are collinear (second singular value "
                f"{s[1]:.3g} mm); the rotation about their line is undetermined"
            )


class Registration:
    """Base of registered ``registration`` components: ``register(base, target) -> Similarity``."""

    def register(self, base: np.ndarray, target: np.ndarray) -> Similarity:
        raise NotImplementedError


@REGISTRATION.register("umeyama")
class UmeyamaRegistration(Registration):
    """Closed-form least-squares similarity (Umeyama 1991)."""

    def register(self, base: np.ndarray, target: np.ndarray) -> Similarity:
        check_registration_points(base, target)
        return umeyama(np.asarray(base, dtype=float), np.asarray(target, dtype=float))


def umeyama(base: np.ndarray, target: np.ndarray) -> Similarity:
    """Least-squares ``s, R, t`` with ``target ≈ s R base + t``.

    Written out (a dozen lines of SVD) because scipy's Procrustes routines omit scale and
    translation; the Kabsch rotation part is cross-checked in the tests.
    """
    mb, mt = base.mean(axis=0), target.mean(axis=0)
    xb, xt = base - mb, target - mt
    cov = xt.T @ xb / len(base)
    u, d, vt = np.linalg.svd(cov)
    sign = np.ones(3)
    sign[2] = np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0
    rotation = u @ np.diag(sign) @ vt
    var_b = np.mean(np.sum(xb**2, axis=1))
    scale = float(np.sum(d * sign) / var_b)
    return Similarity(rotation=rotation, translation=mt - scale * rotation @ mb, scale=scale)


def similarity_from_parameters(x: np.ndarray) -> Similarity:
    """(Δx, Δy, Δz, φ, θ, ψ, s) → :class:`Similarity` (seed Eq. 5.15–5.17)."""
    return Similarity(rotation=euler_zyz_to_matrix(*x[3:6]), translation=np.asarray(x[:3]), scale=float(x[6]))


def mean_distance(similarity: Similarity, base: np.ndarray, target: np.ndarray) -> float:
    """The registration objective f_reg (seed Eq. 5.14): mean distance of the moved base points to the targets, mm."""
    return float(np.mean(np.linalg.norm(similarity.apply(base) - target, axis=1)))


@REGISTRATION.register("similarity_nm")
@declared
class NelderMeadRegistration(Registration):
    """The seed's registration: Nelder–Mead on the mean distance (Eq. 5.14, 5.18), restarted.

    The search starts at the closed-form (Umeyama) solution and steps the rotation as a rotation
    vector on it (see the module docs); each simplex spans ``initial_step_mm`` /
    ``initial_step_rad`` / ``initial_step_scale`` around the current best point, and the search is
    restarted with a fresh simplex there until a restart improves the mean distance by less than
    ``restart_tolerance_mm`` (a lone Nelder–Mead run can stall on this non-smooth objective).
    """

    initial_step_mm: Annotated[float, Gt(0), Unit("mm"), Doc("simplex step of the translation")] = 10.0
    initial_step_rad: Annotated[float, Gt(0), Unit("rad"), Doc("simplex step of the rotation")] = 0.1
    initial_step_scale: Annotated[float, Gt(0), Doc("simplex step of the scale factor")] = 0.01
    xatol: Annotated[float, Ge(0), Doc("Nelder–Mead parameter tolerance (mm, rad, scale)")] = 1e-10
    fatol: Annotated[float, Ge(0), Unit("mm"), Doc("Nelder–Mead objective tolerance")] = 1e-12
    max_iterations: Annotated[int, Ge(1), Doc("most Nelder–Mead iterations per run")] = 20000
    max_restarts: Annotated[int, Ge(1), Doc("most Nelder–Mead runs")] = 30
    restart_tolerance_mm: Annotated[float, Ge(0), Unit("mm"), Doc("least improvement that earns a restart")] = 1e-10

    def register(self, base: np.ndarray, target: np.ndarray) -> Similarity:
        check_registration_points(base, target)
        base, target = np.asarray(base, dtype=float), np.asarray(target, dtype=float)
        start = umeyama(base, target)

        def transform(x: np.ndarray) -> Similarity:
            # x = (translation, rotation vector of the increment on the start rotation, scale).
            rotation = Rotation.from_rotvec(x[3:6]).as_matrix() @ start.rotation
            return Similarity(rotation=rotation, translation=x[:3], scale=float(x[6]))

        def objective(x: np.ndarray) -> float:
            return mean_distance(transform(x), base, target)

        x = np.concatenate([start.translation, [0.0, 0.0, 0.0, start.scale]])
        steps = np.array([self.initial_step_mm] * 3 + [self.initial_step_rad] * 3 + [self.initial_step_scale])
        best = objective(x)
        for _ in range(self.max_restarts):
            simplex = np.vstack([x, x + np.diag(steps)])
            res = minimize(
                objective,
                x,
                method="Nelder-Mead",
                options={
                    "initial_simplex": simplex,
                    "xatol": self.xatol,
                    "fatol": self.fatol,
                    "maxiter": self.max_iterations,
                    "maxfev": 2 * self.max_iterations,
                },
            )
            improvement = best - res.fun
            if res.fun < best:
                x, best = res.x, float(res.fun)
            if improvement < self.restart_tolerance_mm:
                break
        return transform(x)
