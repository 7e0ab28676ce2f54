"""Simulation of the seed's calibration protocol (§5.6.3–5.6.4).

Fixed points are tip positions of random configurations within the limits (so they lie in the
working envelope); for each point, joint configurations that reach it are found by inverse
kinematics from random starting values, keeping only configurations whose intermediate frame
origins differ by at least ``min_separation_mm`` from those already kept (for the PUMA only four
arm postures reach a point; copies that differ only in the wrist add no position information).
Registration and evaluation configurations are uniform within the limits. Joint noise is uniform
±``revolute_noise_rad`` / ±``prismatic_noise_mm``.
"""

from __future__ import annotations

import numpy as np

from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.kinematics.dh import DHRobot
from sensorbot.kinematics.ik import ik_position


def _distinct(robot: DHRobot, candidates: np.ndarray, wanted: int, min_separation_mm: float) -> np.ndarray:
    """Greedily pick up to ``wanted`` candidates whose frame origins differ pairwise enough."""
    origins = robot.frames(candidates)[:, 1:-1, :3, 3]
    chosen: list[int] = []
    for k in range(len(candidates)):
        if all(np.max(np.linalg.norm(origins[k] - origins[j], axis=1)) >= min_separation_mm for j in chosen):
            chosen.append(k)
            if len(chosen) == wanted:
                break
    return candidates[chosen]


def configurations_reaching(
    robot: DHRobot,
    point_mm: np.ndarray,
    count: int,
    rng: np.random.Generator,
    min_separation_mm: float = 10.0,
    attempts: int = 400,
    ik_tol_mm: float = 1e-7,
) -> np.ndarray | None:
    """``count`` distinct configurations placing the tip at ``point_mm`` (IK from random starts), or None."""
    starts = robot.random_configurations(rng, attempts)
    res = ik_position(robot, np.broadcast_to(point_mm, (attempts, 3)), starts, tol_mm=ik_tol_mm)
    found = res.q[res.converged]
    if len(found) < count:
        return None
    picked = _distinct(robot, found, count, min_separation_mm)
    return picked if len(picked) == count else None


def fixed_point_protocol(
    robot: DHRobot,
    rng: np.random.Generator,
    n_points: int,
    configurations_per_point: int,
    points_mm: np.ndarray | None = None,
    min_separation_mm: float = 10.0,
    max_point_draws: int = 50,
    ik_tol_mm: float = 1e-7,
) -> tuple[np.ndarray, FixedPointData]:
    """Fixed points (given, or drawn in the envelope) and noise-free configurations reaching each.

    Given points that cannot be reached ``configurations_per_point`` ways raise a ValueError
    naming the point.
    """
    points: list[np.ndarray] = []
    qs: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    if points_mm is not None:
        for i, p in enumerate(np.asarray(points_mm, dtype=float).reshape(-1, 3)):
            q = configurations_reaching(robot, p, configurations_per_point, rng, min_separation_mm, ik_tol_mm=ik_tol_mm)
            if q is None:
                raise ValueError(
                    f"fixed_points_mm[{i}] = {p.tolist()}: inverse kinematics found fewer than "
                    f"{configurations_per_point} distinct configurations of {robot.name!r} reaching it "
                    "within the joint limits (outside the working envelope?)"
                )
            points.append(p)
            qs.append(q)
            labels.append(np.full(len(q), i))
    else:
        draws = 0
        while len(points) < n_points:
            draws += 1
            if draws > max_point_draws * n_points:
                raise ValueError(
                    f"could not find {n_points} fixed points reachable by {configurations_per_point} "
                    f"distinct configurations of {robot.name!r}"
                )
            p = robot.positions(robot.random_configurations(rng, 1))[0]
            q = configurations_reaching(robot, p, configurations_per_point, rng, min_separation_mm, ik_tol_mm=ik_tol_mm)
            if q is None:
                continue
            labels.append(np.full(len(q), len(points)))
            points.append(p)
            qs.append(q)
    return np.array(points), FixedPointData(q=np.vstack(qs), point=np.concatenate(labels))


def add_joint_noise(
    robot: DHRobot, q: np.ndarray, rng: np.random.Generator, revolute_noise_rad: float, prismatic_noise_mm: float
) -> np.ndarray:
    """Uniform joint-reading noise (seed §5.6.4.1): ±rad on revolute, ±mm on prismatic columns."""
    half = robot.joint_noise_scale(revolute_noise_rad, prismatic_noise_mm)
    return q + rng.uniform(-1.0, 1.0, size=q.shape) * half
