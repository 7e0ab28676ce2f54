"""Recorded joint data for calibration: two small CSV formats (seed §5.6.5, §5.4.6).

Both: lines starting with ``#`` are comments (state the robot and units there); then a header row;
one row per recorded pose. ``q1..qN`` are the moving joints in the robot's column order, radians
for revolute and millimetres for prismatic joints (the units of the robot YAML files). Rows are
counted from 1 at the first line after the header (comment lines not counted).

*Fixed points* — header ``point,q1,...,qN``; ``point`` is the fixed-point label (any text or
integer), every point needs ≥ 2 poses and all together ≥ 4·n_rows/3 (seed Eq. 5.8)::

    # robot: microscribe_g2x, rad
    point,q1,q2,q3,q4,q5
    A,0.120000,-0.830000,1.020000,0.400000,-0.210000
    A,0.350000,-0.610000,0.790000,-1.100000,0.520000

*Registration* — header ``fiducial,q1,...,qN,x_mm,y_mm,z_mm``: the joint readings with the tip on a
fiducial and that fiducial's coordinates in the target frame (CT, tracker or phantom), mm; at
least three fiducials, not all on one line::

    # robot: microscribe_g2x; target frame: CT of phantom 3, mm
    fiducial,q1,q2,q3,q4,q5,x_mm,y_mm,z_mm
    F1,0.100000,-0.700000,0.900000,0.200000,0.000000,12.500000,40.100000,-3.200000
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.calibration.registration import RegistrationReadings
from sensorbot.kinematics.dh import DHRobot

TARGET_COLUMNS = ("x_mm", "y_mm", "z_mm")


def read_fixed_point_csv(path: str | Path, robot: DHRobot) -> FixedPointData:
    """Read and check a fixed-point CSV for ``robot``; errors name the file, row and column."""
    path = Path(path)
    frame = read_table(path)
    expected = ["point"] + [f"q{i + 1}" for i in range(robot.n_dof)]
    check_columns(path, list(frame.columns), expected, robot)
    values = numeric_block(path, frame, expected[1:])
    data = FixedPointData(q=values, point=frame["point"].astype(str).to_numpy())
    limits = robot.limits
    outside = ~((data.q >= limits[:, 0] - 1e-9) & (data.q <= limits[:, 1] + 1e-9))
    if outside.any():
        row, col = np.argwhere(outside)[0]
        raise ValueError(
            f"{path}: row {row + 1}, {expected[1 + col]} = {data.q[row, col]} is outside the joint limits "
            f"{limits[col].tolist()} (wrong units? revolute joints are in rad, prismatic in mm)"
        )
    try:
        data.validate(robot, where=str(path))
    except ValueError as exc:
        raise ValueError(f"{exc} ({len(data.q)} data rows)") from exc
    return data


def read_table(path: Path):
    """The CSV as a pandas frame (comments dropped), or a one-line error naming the file."""
    import pandas as pd

    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        return pd.read_csv(path, comment="#", skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable CSV table: {str(exc).splitlines()[0]}") from exc


def check_columns(path: Path, columns: list[str], expected: list[str], robot: DHRobot) -> None:
    """Header check: missing columns and a joint count that does not match the robot, named."""
    joints = [c for c in columns if c.startswith("q") and c[1:].isdigit()]
    if len(joints) != robot.n_dof:
        raise ValueError(
            f"{path}: header row: {len(joints)} joint columns ({', '.join(joints) or 'none'}) but robot "
            f"{robot.name!r} has {robot.n_dof} moving joints {robot.joint_types} and needs {expected}"
        )
    missing = [c for c in expected if c not in columns]
    if missing or columns != expected:
        raise ValueError(
            f"{path}: header row: columns {columns}; missing {missing or 'none'}; the robot needs {expected}"
        )


def numeric_block(path: Path, frame, columns: list[str]) -> np.ndarray:
    """The named columns as floats; the first empty or non-numeric cell is an error naming row and column."""
    import pandas as pd

    values = frame[columns].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        row, col = bad[0]
        raise ValueError(f"{path}: row {row + 1}, column {columns[col]!r}: not a number")
    return values


def read_registration_csv(path: str | Path, robot: DHRobot) -> RegistrationReadings:
    """Read and check a registration CSV for ``robot``; errors name the file, row and column."""
    path = Path(path)
    frame = read_table(path)
    joints = [f"q{i + 1}" for i in range(robot.n_dof)]
    expected = ["fiducial", *joints, *TARGET_COLUMNS]
    check_columns(path, list(frame.columns), expected, robot)
    q = numeric_block(path, frame, joints)
    target = numeric_block(path, frame, list(TARGET_COLUMNS))
    if len(q) < 3:
        raise ValueError(
            f"{path}: {len(q)} data rows; the registration needs at least three fiducials (seven unknowns)"
        )
    centred = target - target.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if sv[1] <= 1e-6 * max(sv[0], 1.0):
        off_line = np.linalg.norm(centred - np.outer(centred @ vt[0], vt[0]), axis=1)
        raise ValueError(
            f"{path}: rows 1-{len(q)}: the fiducials are collinear (largest distance from their common line "
            f"{off_line.max():.3g} mm, row {int(np.argmax(off_line)) + 1}); the rotation about that line is "
            "undetermined: add a fiducial off the line"
        )
    return RegistrationReadings(q=q, target=target)
