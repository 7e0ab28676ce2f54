"""Probe tracking: joint angles → forward kinematics → probe tip in image coordinates (seed Eq. 4.1–4.4).

``B_T_EE`` comes from the robot's DH model (any ``robot`` config; the MicroScribe of Table 4.1/5.9 by
default, whose last, fixed row is the stylus transform), the probe is a fixed ``EE_T_RP`` on the end
effector (Eq. 4.3: −14.2875 mm along x, −268.2875 mm along z), and the fiducial registration gives
``S_T_B`` (skull/image from base). So ``S_T_RP = S_T_B · B_T_EE · EE_T_RP`` (Eq. 4.2 and 4.4).

A pose older than ``stale_after_s`` (default 0.5 s) is reported stale: a lost tracker shows as lost,
not as a frozen probe.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

EE_T_RP_SEED = np.array(
    [
        [1.0, 0.0, 0.0, -14.2875],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -268.2875],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
"""Seed Eq. 4.3: the Raman probe tip in the MicroScribe end-effector frame (mm)."""


def homogeneous(matrix: Sequence[Sequence[float]] | np.ndarray | None, what: str) -> np.ndarray:
    """A validated 4×4 homogeneous transform (identity for None)."""
    if matrix is None:
        return np.eye(4)
    out = np.asarray(matrix, dtype=float)
    if out.shape != (4, 4) or not np.allclose(out[3], [0, 0, 0, 1]):
        raise ValueError(f"{what} must be a 4×4 homogeneous matrix with last row 0 0 0 1, got {out.tolist()}")
    return out


@dataclass(frozen=True)
class TrackedPose:
    """The probe tip pose in image coordinates (``S_T_RP``, mm) at ``timestamp_s``; ``stale`` if too old."""

    matrix: np.ndarray
    timestamp_s: float
    stale: bool

    @property
    def tip_mm(self) -> np.ndarray:
        return self.matrix[:3, 3]


class ProbeTracker:
    """Batched ``S_T_RP`` from joint configurations of a :class:`~sensorbot.kinematics.dh.DHRobot`.

    ``robot`` is anything with ``fkine(q) -> (n, 4, 4)``; ``ee_t_rp`` the probe offset (Eq. 4.3 by
    default), ``s_t_b`` the registration (identity until one is set).
    """

    def __init__(
        self,
        robot: object,
        ee_t_rp: np.ndarray | Sequence[Sequence[float]] | None = None,
        s_t_b: np.ndarray | Sequence[Sequence[float]] | None = None,
        stale_after_s: float = 0.5,
    ) -> None:
        if stale_after_s <= 0:
            raise ValueError(f"stale_after_s must be > 0, got {stale_after_s}")
        self.robot = robot
        self.ee_t_rp = EE_T_RP_SEED.copy() if ee_t_rp is None else homogeneous(ee_t_rp, "ee_t_rp")
        self.s_t_b = homogeneous(s_t_b, "s_t_b")
        self.stale_after_s = stale_after_s
        self._last: TrackedPose | None = None

    def base_poses(self, joints: np.ndarray) -> np.ndarray:
        """``B_T_RP`` for joint configurations ``(n, dof)`` (rad / mm): Eq. 4.1 times Eq. 4.3."""
        return self.robot.fkine(np.atleast_2d(joints)) @ self.ee_t_rp  # type: ignore[attr-defined]

    def poses(self, joints: np.ndarray) -> np.ndarray:
        """``S_T_RP`` for joint configurations ``(n, dof)``: Eq. 4.4."""
        return self.s_t_b @ self.base_poses(joints)

    def tips(self, joints: np.ndarray) -> np.ndarray:
        """Probe tip positions ``(n, 3)`` in image coordinates (mm)."""
        return self.poses(joints)[:, :3, 3]

    def update(self, joints: np.ndarray, timestamp_s: float) -> TrackedPose:
        """Track one new reading (device timestamp where the device has one)."""
        self._last = TrackedPose(self.poses(joints)[0], float(timestamp_s), False)
        return self._last

    def current(self, now_s: float) -> TrackedPose | None:
        """The latest pose, flagged stale if it is older than ``stale_after_s`` at ``now_s``."""
        if self._last is None:
            return None
        stale = now_s - self._last.timestamp_s > self.stale_after_s
        return TrackedPose(self._last.matrix, self._last.timestamp_s, stale)
