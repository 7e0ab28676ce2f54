"""DH forward kinematics, Jacobians and the robot YAML files.

Oracles: the Robotics Toolbox for Python built from our tables (its shipped PUMA has a 0.672 m
pedestal and its Stanford a3 = 0.0203 m and no tool, so its own models are not used), hand-derived
transforms of a planar 2-link arm, finite differences, and the seed's tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from sensorbot.kinematics.dh import DHRobot, Link, link_transforms, orientation_error
from sensorbot.registry import ROBOT_MODEL, ConfigError, build

CONF = Path(__file__).resolve().parents[2] / "conf" / "robot"
SEED_ROBOTS = ["aesop1000", "microscribe_g2x", "puma560", "stanford_arm"]


def load(name: str) -> DHRobot:
    return build(
        ROBOT_MODEL, yaml.safe_load((CONF / f"{name}.yaml").read_text()), source=f"conf/robot/{name}.yaml"
    ).robot


def rtb_robot(robot: DHRobot, modified: bool):
    """The same table as a Robotics Toolbox robot (metres)."""
    rtb = pytest.importorskip("roboticstoolbox")
    links = []
    for link in robot.links:
        kw = {"alpha": link.alpha, "a": link.a / 1000.0}
        if link.joint_type == "prismatic":
            cls = rtb.PrismaticMDH if modified else rtb.PrismaticDH
            links.append(cls(theta=link.theta, offset=link.d / 1000.0, qlim=[0, 1], **kw))
        else:
            cls = rtb.RevoluteMDH if modified else rtb.RevoluteDH
            links.append(cls(d=link.d / 1000.0, offset=link.theta, **kw))
    return rtb.DHRobot(links)


@pytest.mark.parametrize("name", ["puma560", "stanford_arm", "microscribe_g2x"])
@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_forward_kinematics_matches_robotics_toolbox(name: str, convention: str) -> None:
    robot = load(name)
    if robot.links[-1].joint_type == "fixed":
        pytest.skip("rows with fixed joints have no single Robotics Toolbox link type")
    from dataclasses import replace

    robot = replace(robot, convention=convention)
    oracle = rtb_robot(robot, modified=convention == "modified")
    q = robot.random_configurations(np.random.default_rng(1), 25)
    ours = robot.fkine(q)
    q_m = np.where(np.array(robot.joint_types) == "prismatic", q / 1000.0, q)
    for k in range(len(q)):
        theirs = oracle.fkine(q_m[k]).A
        np.testing.assert_allclose(ours[k, :3, :3], theirs[:3, :3], atol=1e-12)
        np.testing.assert_allclose(ours[k, :3, 3] / 1000.0, theirs[:3, 3], atol=1e-12)


def test_microscribe_modified_matches_robotics_toolbox_with_fixed_row_as_tool() -> None:
    rtb = pytest.importorskip("roboticstoolbox")
    sm = pytest.importorskip("spatialmath")
    robot = load("microscribe_g2x")
    moving = DHRobot(links=robot.links[:-1], convention="modified")
    last = robot.links[-1]
    oracle = rtb_robot(moving, modified=True)
    tool = link_transforms("modified", last.alpha, last.a / 1000.0, last.theta, last.d / 1000.0)
    oracle = rtb.DHRobot(oracle.links, tool=sm.SE3(tool, check=False))
    q = robot.random_configurations(np.random.default_rng(2), 20)
    ours = robot.fkine(q)
    for k in range(len(q)):
        theirs = oracle.fkine(q[k]).A
        np.testing.assert_allclose(ours[k, :3, 3] / 1000.0, theirs[:3, 3], atol=1e-12)
        np.testing.assert_allclose(ours[k, :3, :3], theirs[:3, :3], atol=1e-12)


def test_planar_two_link_arm_against_hand_derived_transform() -> None:
    a1, a2 = 300.0, 200.0
    robot = DHRobot(
        links=(Link("revolute", 0.0, a1, 0.0, 0.0), Link("revolute", 0.0, a2, 0.0, 0.0)), convention="standard"
    )
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (50, 2))
    t = robot.fkine(q)
    c1, s1, c12, s12 = np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q.sum(1)), np.sin(q.sum(1))
    np.testing.assert_allclose(t[:, 0, 3], a1 * c1 + a2 * c12, atol=1e-10)
    np.testing.assert_allclose(t[:, 1, 3], a1 * s1 + a2 * s12, atol=1e-10)
    np.testing.assert_allclose(t[:, 0, 0], c12, atol=1e-12)
    # Craig's form puts a_{i-1} before the rotation: the tool point must be the last frame's origin
    # shifted by a2 along its x axis for the same arm.
    modified = DHRobot(
        links=(Link("revolute", 0.0, 0.0, 0.0, 0.0), Link("revolute", 0.0, a1, 0.0, 0.0)),
        convention="modified",
        tool=np.array([[1, 0, 0, a2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
    )
    np.testing.assert_allclose(modified.positions(q), t[:, :3, 3], atol=1e-10)


@pytest.mark.parametrize("name", SEED_ROBOTS)
def test_geometric_jacobian_matches_finite_differences(name: str) -> None:
    robot = load(name)
    q = robot.random_configurations(np.random.default_rng(4), 5)
    jac = robot.jacobian(q)
    eps = 1e-6
    for j in range(robot.n_dof):
        dq = np.zeros(robot.n_dof)
        dq[j] = eps
        num = (robot.positions(q + dq) - robot.positions(q - dq)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :3, j], num, atol=1e-5)


def test_geometric_jacobian_matches_robotics_toolbox() -> None:
    robot = load("stanford_arm")
    oracle = rtb_robot(robot, modified=False)
    q = robot.random_configurations(np.random.default_rng(5), 5)
    q_m = np.where(np.array(robot.joint_types) == "prismatic", q / 1000.0, q)
    ours = robot.jacobian(q)
    prismatic = np.array(robot.joint_types) == "prismatic"
    for k in range(len(q)):
        theirs = oracle.jacob0(q_m[k])
        # ours: linear rows in mm per rad (revolute) / mm per mm (prismatic); theirs in m per rad / m per m
        lin = ours[k, :3] / np.where(prismatic, 1.0, 1000.0)
        np.testing.assert_allclose(lin, theirs[:3], atol=1e-10)
        np.testing.assert_allclose(ours[k, 3:], theirs[3:], atol=1e-12)


@pytest.mark.parametrize("name", SEED_ROBOTS)
def test_parameter_jacobian_matches_finite_differences(name: str) -> None:
    robot = load(name)
    q = robot.random_configurations(np.random.default_rng(6), 4)
    p = robot.parameters.ravel()
    jac = robot.parameter_jacobian(q)
    eps = 1e-6
    for k in range(len(p)):
        dp = np.zeros_like(p)
        dp[k] = eps
        num = (robot.positions(q, p + dp) - robot.positions(q, p - dp)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, k], num, atol=2e-5, err_msg=robot.parameter_names()[k])


def test_orientation_error_is_the_rotation_angle() -> None:
    from scipy.spatial.transform import Rotation

    a = Rotation.random(20, random_state=1)
    delta = Rotation.from_rotvec(np.random.default_rng(1).normal(size=(20, 3)) * 0.3)
    err = orientation_error(a.as_matrix(), (delta * a).as_matrix())
    np.testing.assert_allclose(err, delta.magnitude(), atol=1e-9)


# ---------------------------------------------------------------- YAML files vs the seed


@pytest.mark.parametrize("name", SEED_ROBOTS)
def test_perturbed_models_follow_the_seed_rules(name: str) -> None:
    """§5.6.3.2: lengths perturbed by at most 15 mm, angles by at most 0.25 rad; same structure."""
    true, pert = load(name), load(f"{name}_perturbed")
    assert (true.convention, true.joint_types, true.n_links) == (pert.convention, pert.joint_types, pert.n_links)
    diff = pert.parameters.ravel() - true.parameters.ravel()
    lengths = true.length_mask()
    assert np.all(np.abs(diff[lengths]) <= 15.0 + 1e-9)
    assert np.all(np.abs(diff[~lengths]) <= 0.25 + 1e-9)
    np.testing.assert_allclose(true.limits, pert.limits)


def test_seed_table_values_spot_checks() -> None:
    """A few entries read off the seed's tables (5.6, 5.9, 5.12, 5.15, 5.4) and Table 4.1."""
    aesop = load("aesop1000")
    assert aesop.links[1].a == 384.44 and aesop.links[6].d == -275.42
    np.testing.assert_allclose(aesop.limits[0], [0.0, 320.0])
    np.testing.assert_allclose(aesop.limits[1], [-2.1062, 2.1062])
    assert aesop.links[3].joint_type == "fixed"  # joint 4 locked (Table 5.4)
    ms = load("microscribe_g2x")
    # Table 4.1 gives alpha as multiples of pi with 4 digits: consistent with Table 5.9
    for i, mult in enumerate([0.0, 0.4999, -0.0002, 0.4972, -0.5007, -0.4994]):
        assert abs(ms.links[i].alpha / np.pi - mult) < 5e-5
    for i, (a, d) in enumerate(
        [(0, 210.82), (24.18, -22.53), (260.68, -0.30), (13.89, 234.70), (-10.26, 8.10), (10.16, -134.16)]
    ):
        assert abs(ms.links[i].a - a) <= 0.005 + 1e-9 and abs(ms.links[i].d - d) <= 0.005 + 1e-9
    assert load("puma560").links[2].a == 20.3 and load("stanford_arm").links[5].d == 263.0


def test_point_contact_robot_reproduces_table_5_3() -> None:
    """Open-loop tip of the true and calibrated point-contact models (Tables 5.1 and 5.3).

    The joint values are printed to 4 decimals, which moves the tip by up to ~0.1 mm: agreement is
    to 0.15 mm; the difference between the two models is exact (it is independent of the rounding).
    """
    true = load("point_contact_robot")
    calibrated = true.with_parameters(
        np.vstack([[true.links[0].alpha, true.links[0].a, 0.1454, 1683.6], true.parameters[1:]])
    )
    q = np.array(
        [[0.7019, 1.1987, -1.5348, -1.0081, -1.1480, -0.6245], [1.3863, 0.0161, 0.2820, 0.2294, -1.9752, -0.8118]]
    )
    table_true = np.array([-0.7370, 0.7054, 1.4294]) * 1000
    table_cal = np.array([-0.7547, 0.6864, 1.3910]) * 1000
    np.testing.assert_allclose(true.positions(q), np.tile(table_true, (2, 1)), atol=0.15)
    np.testing.assert_allclose(calibrated.positions(q), np.tile(table_cal, (2, 1)), atol=0.15)
    # Closed loop (Table 5.2): the loop-closing row of Table 5.1 takes the tip to the origin.
    loop = link_transforms("standard", 3.6, 737.0, 0.0, 1594.0)
    closed = loop @ true.fkine(q)
    np.testing.assert_allclose(closed[:, :3, 3], 0.0, atol=0.15)
    loop_cal = link_transforms("standard", 3.6, 754.7, 0.0, 1551.2)
    np.testing.assert_allclose((loop_cal @ calibrated.fkine(q))[:, :3, 3], 0.0, atol=0.15)


# ---------------------------------------------------------------- bad input


def node(**override):
    base = yaml.safe_load((CONF / "puma560.yaml").read_text())
    base.update(override)
    return base


def test_robot_models_keep_their_parameters_and_build_the_robot_once(tmp_path: Path) -> None:
    from sensorbot.kinematics.robot_model import DHRobotFile, DHRobotModel

    values = {k: v for k, v in node().items() if k != "name"}
    model = DHRobotModel(**values)
    assert model.joints is values["joints"]  # kept as given (a clone passes the same objects back)
    assert model.robot is model.robot and model.robot.n_links == len(values["joints"])
    with pytest.raises(ConfigError, match=r"^path: robot file '.*absent\.yaml' does not exist"):
        DHRobotFile(path=str(tmp_path / "absent.yaml"))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda n: n["joints"][1].pop("d"), "joints[1]: missing DH field 'd'"),
        (lambda n: n["joints"][2].update(offset=1.0), "joints[2]: unknown field 'offset'"),
        (lambda n: n["joints"][0].update(type="rotary"), "joints[0].type: 'rotary' is not a joint type"),
        (
            lambda n: n["joints"][3].update(limits=[1.0, -1.0]),
            "joints[3].limits: minimum 1.0 is not below maximum -1.0",
        ),
        (lambda n: n["joints"][3].update(type="prismatic"), "joints[3].limits: a prismatic joint needs limits"),
        (lambda n: n.pop("units"), "units: missing"),
        (lambda n: n.update(units={"length": "m", "angle": "rad"}), "units:"),
        (
            lambda n: n.update(convention="craig"),
            "robot.convention (in conf/robot/puma560.yaml): 'craig' is not a valid Literal['standard', 'modified']",
        ),
    ],
)
def test_bad_robot_files_name_the_file_and_field(change, message: str) -> None:
    bad = node()
    change(bad)
    with pytest.raises(ConfigError) as err:
        build(ROBOT_MODEL, bad, where="robot", source="conf/robot/puma560.yaml")
    assert "conf/robot/puma560.yaml" in str(err.value)
    assert message in str(err.value)
