"""Evaluation of calibrated and registered models (seed §5.6.3.5, Eq. 5.19–5.20).

Position error is the distance between the true model's tip and the registered model's tip;
orientation error the shortest angle between their tool orientations, ``2 acos |q_t · q_c|``.
Means are reported with a 95 % confidence interval (Student t, as in Tables 5.8–5.29).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from sensorbot.calibration.registration import Similarity
from sensorbot.kinematics.dh import DHRobot, orientation_error


def mean_with_ci(values: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Mean and the half-width of its ``level`` confidence interval (Student t)."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    mean = float(values.mean())
    if n < 2:
        return mean, float("nan")
    sem = float(values.std(ddof=1) / np.sqrt(n))
    return mean, float(stats.t.ppf(0.5 + level / 2, n - 1) * sem)


@dataclass(frozen=True)
class PoseErrors:
    """Per-configuration position (mm) and orientation (rad) errors."""

    position_mm: np.ndarray
    orientation_rad: np.ndarray

    def summary(self, prefix: str, level: float = 0.95) -> dict[str, float]:
        pm, pci = mean_with_ci(self.position_mm, level)
        om, oci = mean_with_ci(self.orientation_rad, level)
        return {
            f"{prefix}mean_position_error_mm": pm,
            f"{prefix}mean_position_error_ci95_mm": pci,
            f"{prefix}mean_orientation_error_rad": om,
            f"{prefix}mean_orientation_error_ci95_rad": oci,
        }


def pose_errors(true_robot: DHRobot, model: DHRobot, q: np.ndarray, registration: Similarity | None) -> PoseErrors:
    """Errors of ``model`` (registered into the true base frame if given) against ``true_robot``."""
    t_true = true_robot.fkine(q)
    t_model = model.fkine(q)
    p_model, r_model = t_model[:, :3, 3], t_model[:, :3, :3]
    if registration is not None:
        p_model = registration.apply(p_model)
        r_model = registration.apply_rotation(r_model)
    return PoseErrors(
        position_mm=np.linalg.norm(t_true[:, :3, 3] - p_model, axis=1),
        orientation_rad=orientation_error(t_true[:, :3, :3], r_model),
    )
