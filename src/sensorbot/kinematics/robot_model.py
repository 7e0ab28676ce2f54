"""The ``dh`` robot_model component: a DH robot built from its YAML node (``conf/robot/*.yaml``).

File format (millimetres and radians, stated in ``units``)::

    name: dh
    label: PUMA 560 (seed Table 5.12, true model)
    convention: standard          # or modified (Craig)
    units: {length: mm, angle: rad}
    joints:                       # one row per DH row, in order
      - {type: revolute, alpha: 1.5708, a: 0.0, theta: 0.0, d: 0.0, limits: [-3.1416, 3.1416]}
      - {type: prismatic, alpha: 0.0, a: 0.0, theta: -1.5708, d: 0.0, limits: [0.0, 1000.0]}
      - {type: fixed, alpha: 1.5708, a: 0.0, theta: 1.5708, d: 0.0}
    base: {xyz: [0, 0, 0], euler_zyz: [0, 0, 0]}   # optional, mm and rad
    tool: {xyz: [0, 0, 0], euler_zyz: [0, 0, 0]}   # optional

For a revolute joint ``theta`` is the fixed offset θ_off; for a prismatic joint ``d`` is d_off.
Revolute joints without ``limits`` turn a full 2π (−π…π); prismatic joints must give limits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np

from sensorbot.kinematics.dh import PARAMETER_FIELDS, DHRobot, Link, transform_from_spec
from sensorbot.registry import INPUT_PATH, ROBOT_MODEL, ConfigError
from sensorbot.registry.declare import Doc, declared

JOINT_TYPES = ("revolute", "prismatic", "fixed")
JOINT_KEYS = frozenset({"type", *PARAMETER_FIELDS, "limits"})
UNITS = {"length": "mm", "angle": "rad"}


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _transform(spec: Mapping[str, Any] | None, where: str) -> np.ndarray:
    if spec is None:
        return np.eye(4)
    unknown = set(spec) - {"xyz", "euler_zyz"}
    if unknown:
        raise ValueError(f"{where}: unknown key {sorted(unknown)[0]!r}; expected 'xyz' (mm) and 'euler_zyz' (rad)")
    xyz = spec.get("xyz", [0.0, 0.0, 0.0])
    eul = spec.get("euler_zyz", [0.0, 0.0, 0.0])
    for key, vec in (("xyz", xyz), ("euler_zyz", eul)):
        if not isinstance(vec, Sequence) or len(vec) != 3:
            raise ValueError(f"{where}.{key}: expected 3 numbers, got {vec!r}")
    return transform_from_spec(
        [_number(v, f"{where}.xyz[{i}]") for i, v in enumerate(xyz)],
        [_number(v, f"{where}.euler_zyz[{i}]") for i, v in enumerate(eul)],
    )


def parse_link(row: Any, where: str) -> Link:
    """Validate one ``joints`` row and return its :class:`Link`."""
    if not isinstance(row, Mapping):
        raise ValueError(f"{where}: expected a mapping with type, alpha, a, theta, d, got {row!r}")
    unknown = set(row) - JOINT_KEYS
    if unknown:
        raise ValueError(
            f"{where}: unknown field {sorted(unknown)[0]!r}; a DH row has exactly "
            f"type, alpha, a, theta, d and optional limits"
        )
    missing = [k for k in ("type", *PARAMETER_FIELDS) if k not in row]
    if missing:
        raise ValueError(f"{where}: missing DH field {missing[0]!r} (a row needs type, alpha, a, theta, d)")
    joint_type = row["type"]
    if joint_type not in JOINT_TYPES:
        raise ValueError(f"{where}.type: {joint_type!r} is not a joint type; expected one of {', '.join(JOINT_TYPES)}")
    values = {k: _number(row[k], f"{where}.{k}") for k in PARAMETER_FIELDS}
    limits = row.get("limits")
    if limits is not None:
        if not isinstance(limits, Sequence) or len(limits) != 2:
            raise ValueError(f"{where}.limits: expected [min, max], got {limits!r}")
        lo, hi = (_number(v, f"{where}.limits[{i}]") for i, v in enumerate(limits))
        if joint_type == "fixed":
            if lo != 0.0 or hi != 0.0:
                raise ValueError(f"{where}.limits: a fixed joint does not move; give [0, 0] or no limits")
            limits = None
        elif lo >= hi:
            raise ValueError(f"{where}.limits: minimum {lo} is not below maximum {hi} (inverted or empty range)")
        else:
            limits = (lo, hi)
    elif joint_type == "prismatic":
        raise ValueError(f"{where}.limits: a prismatic joint needs limits [min, max] in mm")
    return Link(joint_type=joint_type, limits=limits, **values)


def robot_from_node(
    convention: str,
    joints: Sequence[Any],
    units: Mapping[str, str] | None,
    base: Mapping[str, Any] | None = None,
    tool: Mapping[str, Any] | None = None,
    label: str = "robot",
    first_index: int = 1,
) -> DHRobot:
    """Validate a robot node (see the module docstring) and build the :class:`DHRobot`."""
    if units is None:
        raise ValueError("units: missing; state them as units: {length: mm, angle: rad}")
    if dict(units) != UNITS:
        raise ValueError(f"units: {dict(units)!r} is not supported; robot files use {UNITS!r}")
    if convention not in ("standard", "modified"):
        raise ValueError(f"convention: {convention!r} is not a DH convention; expected 'standard' or 'modified'")
    if not joints:
        raise ValueError("joints: a robot needs at least one DH row")
    links = tuple(parse_link(row, f"joints[{i}]") for i, row in enumerate(joints))
    if not any(link.is_variable for link in links):
        raise ValueError("joints: no revolute or prismatic joint; the robot cannot move")
    return DHRobot(
        links=links,
        convention=convention,  # type: ignore[arg-type]
        base=_transform(base, "base"),
        tool=_transform(tool, "tool"),
        name=label,
        first_index=first_index,
    )


@ROBOT_MODEL.register("dh")
@declared
class DHRobotModel:
    """A serial robot given by a DH table in YAML (seed §2.3); ``.robot`` is the :class:`DHRobot`."""

    joints: Annotated[list[dict[str, Any]], Doc("DH rows: type, alpha, a, theta, d (mm, rad), limits")]
    units: Annotated[dict[str, str] | None, Doc("must be {length: mm, angle: rad}")] = None
    convention: Literal["standard", "modified"] = "standard"
    label: Annotated[str, Doc("the robot's name in reports")] = "robot"
    base: Annotated[dict[str, Any] | None, Doc("base frame {xyz (mm), euler_zyz (rad)}")] = None
    tool: Annotated[dict[str, Any] | None, Doc("tool frame {xyz (mm), euler_zyz (rad)}")] = None
    first_index: Annotated[int, Doc("number of the first DH row in parameter names")] = 1

    def check_relations(self) -> None:
        self.robot  # noqa: B018 - builds (and so checks) the DH table on construction

    @cached_property
    def robot(self) -> DHRobot:
        """The :class:`DHRobot` of the table (mm, rad), built once."""
        return robot_from_node(
            self.convention, self.joints, self.units, self.base, self.tool, self.label, self.first_index
        )


@ROBOT_MODEL.register("dh_file")
@declared
class DHRobotFile:
    """A DH robot read from a YAML file (e.g. a calibrated model logged by an experiment)."""

    path: INPUT_PATH

    def check_relations(self) -> None:
        self.robot  # noqa: B018 - reads (and so checks) the file on construction

    @cached_property
    def robot(self) -> DHRobot:
        """The :class:`DHRobot` the file describes (mm, rad), read once."""
        import yaml

        file = Path(self.path).expanduser()
        if not file.is_file():
            raise ConfigError(f"path: robot file {self.path!r} does not exist")
        node = yaml.safe_load(file.read_text())
        if not isinstance(node, Mapping) or node.get("name") != "dh":
            raise ConfigError(f"{self.path}: expected a robot node with 'name: dh'")
        params = {k: v for k, v in node.items() if k != "name"}
        try:
            return robot_from_node(
                params.get("convention", "standard"),
                params.get("joints", []),
                params.get("units"),
                params.get("base"),
                params.get("tool"),
                params.get("label", file.stem),
                params.get("first_index", 1),
            )
        except ValueError as exc:
            raise ConfigError(f"{self.path}: {exc}") from exc


def _spec(transform: np.ndarray) -> dict[str, list[float]] | None:
    from scipy.spatial.transform import Rotation

    if np.allclose(transform, np.eye(4)):
        return None
    eul = Rotation.from_matrix(transform[:3, :3]).as_euler("ZYZ")
    return {"xyz": [float(v) for v in transform[:3, 3]], "euler_zyz": [float(v) for v in eul]}


def robot_to_node(robot: DHRobot, label: str | None = None) -> dict[str, Any]:
    """The YAML node of ``robot`` (inverse of :class:`DHRobotModel`), mm and rad."""
    joints = []
    for link in robot.links:
        row: dict[str, Any] = {"type": link.joint_type}
        row.update({k: float(v) for k, v in zip(PARAMETER_FIELDS, link.parameters, strict=True)})
        if link.limits is not None:
            row["limits"] = [float(link.limits[0]), float(link.limits[1])]
        joints.append(row)
    node: dict[str, Any] = {
        "name": "dh",
        "label": label or robot.name,
        "convention": robot.convention,
        "units": dict(UNITS),
        "joints": joints,
    }
    if robot.first_index != 1:
        node["first_index"] = robot.first_index
    for key, value in (("base", _spec(robot.base)), ("tool", _spec(robot.tool))):
        if value is not None:
            node[key] = value
    return node


def robot_to_yaml(robot: DHRobot, label: str | None = None) -> str:
    import yaml

    return yaml.safe_dump(robot_to_node(robot, label), sort_keys=False)
