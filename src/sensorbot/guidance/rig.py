"""The scanning rig's motion: poses from YAML, inverse kinematics to a tip target, moves that stream tracking.

Seed §4.4.5: the probe is moved to each planned target by inverse kinematics of the robot *model*, and
every joint reading on the way is tracked (streamed to the navigation display), so the operator sees
the probe move. These helpers drive any robot driver with ``move_to(q, wait)`` and ``joints() ->
(device_time, q)``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sensorbot.registry import ConfigError


def pose_from_node(node: Mapping[str, Any] | None, where: str) -> np.ndarray:
    """The 4x4 transform ``{xyz: [x, y, z] mm, euler_zyz: [a, b, c] rad}`` at config key ``where``; None: identity."""
    from sensorbot.kinematics.dh import transform_from_spec

    if node is None:
        return np.eye(4)
    try:
        return transform_from_spec(node.get("xyz", (0, 0, 0)), node.get("euler_zyz", (0, 0, 0)))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: expected {{xyz: [x, y, z] mm, euler_zyz: [a, b, c] rad}}, got {node!r}") from exc


def quaternion_wxyz(rotation: np.ndarray) -> list[float]:
    """The unit quaternion ``[w, x, y, z]`` of a 3x3 rotation (the NDI order; scipy returns ``x, y, z, w``)."""
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return [w, x, y, z]


def nearest_ik(
    robot: Any, target_base: np.ndarray, q_now: np.ndarray, rng: np.random.Generator, restarts: int
) -> np.ndarray | None:
    """Joint angles (rad) that put ``robot``'s tool tip at ``target_base`` (mm, base frame), or None if
    unreachable: position IK from the current configuration and ``restarts`` random ones, the converged
    solution closest to ``q_now`` chosen (the shortest move)."""
    from sensorbot.kinematics.ik import ik_position

    starts = np.vstack([q_now, robot.random_configurations(rng, restarts)])
    result = ik_position(robot, np.repeat(target_base[None], len(starts), axis=0), starts, tol_mm=1e-6)
    if not result.converged.any():
        return None
    good = np.flatnonzero(result.converged)
    return result.q[good[np.argmin(np.abs(result.q[good] - q_now).sum(axis=1))]]


def move_tracking(
    robot: Any, pipeline: Any, q: np.ndarray, settle_s: float, timeout_s: float = 60.0
) -> tuple[int, float]:
    """Move ``robot`` to ``q`` (rad) while passing every joint reading to ``pipeline.on_joints``, until it
    has stayed at ``q`` for ``settle_s``; returns (readings, seconds). TimeoutError after ``timeout_s``."""
    robot.move_to(q, wait=False)
    start = time.monotonic()
    readings = 0
    settled_at = None
    while True:
        device_time, joints = robot.joints()
        pipeline.on_joints(joints, device_time)
        readings += 1
        now = time.monotonic()
        if np.allclose(joints, q, atol=1e-7):
            settled_at = settled_at or now
            if now - settled_at >= settle_s:
                break
        if now - start > timeout_s:
            raise TimeoutError(f"robot did not reach {q} within {timeout_s} s")
    return readings, time.monotonic() - start
