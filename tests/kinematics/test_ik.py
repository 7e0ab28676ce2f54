"""Position inverse kinematics: reaches points to 1e-9 m within the joint limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sensorbot.kinematics.ik import ik_position
from sensorbot.registry import ROBOT_MODEL, build

CONF = Path(__file__).resolve().parents[2] / "conf" / "robot"
SEED_ROBOTS = ["aesop1000", "microscribe_g2x", "puma560", "stanford_arm"]


def load(name: str):
    return build(ROBOT_MODEL, yaml.safe_load((CONF / f"{name}.yaml").read_text())).robot


@pytest.mark.parametrize("name", SEED_ROBOTS)
def test_ik_reaches_random_reachable_points(name: str) -> None:
    robot = load(name)
    rng = np.random.default_rng(7)
    targets = robot.positions(robot.random_configurations(rng, 40))
    res = ik_position(robot, targets, robot.random_configurations(rng, 40), tol_mm=1e-7)
    assert res.converged.mean() >= 0.4  # random starts; the protocol retries the others
    ok = res.converged
    err = np.linalg.norm(robot.positions(res.q[ok]) - targets[ok], axis=1)
    assert np.all(err < 1e-6)  # 1e-9 m
    assert np.all(robot.within_limits(res.q[ok]))


def test_ik_honours_limits_and_reports_unreachable_points() -> None:
    robot = load("aesop1000")
    rng = np.random.default_rng(8)
    far = np.tile([5000.0, 0.0, 0.0], (10, 1))
    res = ik_position(robot, far, robot.random_configurations(rng, 10))
    assert not res.converged.any()
    assert np.all(robot.within_limits(res.q))
