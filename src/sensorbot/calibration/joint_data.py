"""Recorded fixed-point joint configurations: a small CSV format (seed §5.6.5).

Format: lines starting with ``#`` are comments (state the robot and units there); a header row
``point,q1,...,qN``; one row per recorded pose. ``point`` is the fixed-point label (any text or
integer); ``q1..qN`` are the moving joints in the robot's column order, radians for revolute and
millimetres for prismatic joints (the units of the robot YAML files).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.kinematics.dh import DHRobot


def read_fixed_point_csv(path: str | Path, robot: DHRobot) -> FixedPointData:
    """Read and check a fixed-point CSV for ``robot``; errors name the file, row and column."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    frame = pd.read_csv(path, comment="#", skipinitialspace=True)
    expected = ["point"] + [f"q{i + 1}" for i in range(robot.n_dof)]
    if list(frame.columns) != expected:
        raise ValueError(
            f"{path}: columns {list(frame.columns)}; robot {robot.name!r} ({robot.n_dof} moving joints "
            f"{robot.joint_types}) needs {expected}"
        )
    values = frame[expected[1:]].apply(pd.to_numeric, errors="coerce")
    bad = np.argwhere(~np.isfinite(values.to_numpy(dtype=float)))
    if bad.size:
        row, col = bad[0]
        raise ValueError(f"{path}: row {row + 1}, column {expected[1 + col]!r}: not a number")
    data = FixedPointData(q=values.to_numpy(dtype=float), point=frame["point"].astype(str).to_numpy())
    limits = robot.limits
    outside = ~((data.q >= limits[:, 0] - 1e-9) & (data.q <= limits[:, 1] + 1e-9))
    if outside.any():
        row, col = np.argwhere(outside)[0]
        raise ValueError(
            f"{path}: row {row + 1}, {expected[1 + col]} = {data.q[row, col]} is outside the joint limits "
            f"{limits[col].tolist()} (wrong units? revolute joints are in rad, prismatic in mm)"
        )
    return data


def write_fixed_point_csv(path: str | Path, data: FixedPointData, header: str) -> None:
    """Write ``data`` in the format above, with ``header`` as the leading comment lines."""
    lines = [f"# {line}" for line in header.strip().splitlines()]
    lines.append(",".join(["point"] + [f"q{i + 1}" for i in range(data.q.shape[1])]))
    for label, row in zip(data.point, data.q, strict=True):
        lines.append(",".join([str(label)] + [f"{v:.6f}" for v in row]))
    Path(path).write_text("\n".join(lines) + "\n")
