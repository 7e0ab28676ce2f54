"""Position inverse kinematics by damped least squares, batched, honouring joint limits.

The seed generated its fixed-point configurations "by feeding arbitrary starting joint values into
an iterative inverse kinematics algorithm based on the pseudoinverse of the manipulator Jacobian"
(§5.6.3.1). This is that algorithm with Levenberg damping (so it stays stable near singularities):
``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``, after which every joint is put back inside its limits (revolute
joints with a full 2π range are wrapped, others clipped). Orientation is left free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorbot.kinematics.dh import DHRobot


@dataclass(frozen=True)
class IKResult:
    """Joint configurations ``q`` (n, n_dof), the remaining position error (mm) and a success mask."""

    q: np.ndarray
    error_mm: np.ndarray
    converged: np.ndarray


def _project_to_limits(robot: DHRobot, q: np.ndarray) -> np.ndarray:
    lim = robot.limits
    span = lim[:, 1] - lim[:, 0]
    full_turn = np.array([t == "revolute" for t in robot.joint_types]) & (span >= 2 * np.pi - 1e-9)
    wrapped = lim[:, 0] + np.mod(q - lim[:, 0], 2 * np.pi)
    q = np.where(full_turn, wrapped, q)
    return np.clip(q, lim[:, 0], lim[:, 1])


def ik_position(
    robot: DHRobot,
    targets: np.ndarray,
    q0: np.ndarray,
    tol_mm: float = 1e-7,
    damping_mm: float = 1.0,
    max_iterations: int = 300,
) -> IKResult:
    """Solve ``robot.positions(q) = targets`` from starting configurations ``q0`` (both batched).

    ``targets`` (n, 3) in mm, ``q0`` (n, n_dof). Returns the configurations, the final position
    errors (mm) and which rows converged below ``tol_mm`` within the limits.
    """
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    q = _project_to_limits(robot, np.atleast_2d(np.asarray(q0, dtype=float)).copy())
    lam2 = damping_mm**2
    active = np.ones(len(q), dtype=bool)
    err = np.full(len(q), np.inf)
    for _ in range(max_iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        e = targets[idx] - robot.positions(q[idx])
        err[idx] = np.linalg.norm(e, axis=1)
        done = err[idx] < tol_mm
        active[idx[done]] = False
        idx, e = idx[~done], e[~done]
        if idx.size == 0:
            break
        jac = robot.jacobian(q[idx])[:, :3, :]
        # As the error shrinks the damping fades, so the last steps are Gauss-Newton steps.
        scale = np.minimum(1.0, err[idx] / max(damping_mm, 1e-12))[:, None, None]
        jjt = jac @ jac.transpose(0, 2, 1) + lam2 * scale * np.eye(3)
        dq = (jac.transpose(0, 2, 1) @ np.linalg.solve(jjt, e[..., None]))[..., 0]
        q[idx] = _project_to_limits(robot, q[idx] + dq)
    final = np.linalg.norm(targets - robot.positions(q), axis=1)
    return IKResult(q=q, error_mm=final, converged=(final < tol_mm) & robot.within_limits(q))
