"""Experiment ``calibration_real``: a lab's measured data → a calibrated robot registered to its target frame.

The seed's four phases (§5.4) on recorded data: the fixed-point CSV calibrates the initial model
(``robot``), the registration CSV — joint readings with the tip on fiducials and the fiducials'
coordinates in the target frame (CT, tracker or phantom) — registers it (seed protocol, the
``registration`` component), or enters the calibration as data with
``calibration=fixed_point_lm_joint``. The result is logged as ``calibrated_registered_robot.yaml``: the
calibrated DH table with the similarity folded in (base transform = rotation and translation,
lengths × scale), so its tip positions are target-frame coordinates; guidance experiments take it
as ``robot=file robot.path=<that file>``. The CSV formats are in
:mod:`sensorbot.calibration.joint_data`; the packaged examples (synthetic, stated in their headers)
run with no arguments.

Metrics: mean fixed-point deviation before/after (Eq. 5.11), the fiducial registration error (mean
distance of the registered tips to the fiducials, Eq. 5.14), the predicted intrinsic error at the
recorded configurations, and how many parameters and frame orientations the data do not determine.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import ClassVar

import numpy as np

from sensorbot.calibration.fixed_point import deviations_per_point
from sensorbot.calibration.joint_data import read_fixed_point_csv, read_registration_csv
from sensorbot.calibration.registration import mean_distance, registered_robot
from sensorbot.calibration.uncertainty import predicted_model_error
from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.simulated_calibration import describe, frame_determination_counts, log_calibration_artifacts
from sensorbot.kinematics.robot_model import robot_to_yaml
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import declared

EXAMPLES = {
    "fixed_points_path": "microscribe_g2x_lab_fixed_points.csv",
    "registration_path": "microscribe_g2x_lab_registration.csv",
}


def resolve(key: str, path: str | None) -> Path:
    """A user path, or the packaged example (``sensorbot/data/calibration/``)."""
    if path:
        return Path(path).expanduser()
    return Path(str(resources.files("sensorbot") / "data" / "calibration" / EXAMPLES[key]))


@EXPERIMENT.register("calibration_real")
@declared
class CalibrationReal(Experiment):
    """Calibrate and register a robot from a lab's fixed-point and registration CSVs (seed §5.4)."""

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "calibration": "calibration",
        "registration": "registration",
    }

    fixed_points_path: str | None = None
    registration_path: str | None = None

    def run(self, ctx: RunContext) -> dict[str, float]:
        initial = ctx.build("robot_model", "robot").robot
        calibrator = ctx.build("calibration")
        registration = ctx.build("registration")
        where = describe(ctx, "task")
        fp_path = resolve("fixed_points_path", self.fixed_points_path)
        reg_path = resolve("registration_path", self.registration_path)
        try:
            data = read_fixed_point_csv(fp_path, initial)
        except ValueError as exc:
            raise ConfigError(f"{where}.fixed_points_path: {exc}") from exc
        try:
            readings = read_registration_csv(reg_path, initial)
        except ValueError as exc:
            raise ConfigError(f"{where}.registration_path: {exc}") from exc

        if getattr(calibrator, "uses_registration", False):
            result = calibrator.calibrate(initial, data, readings)
        else:
            result = calibrator.calibrate(initial, data)
        similarity = result.registration or registration.register(result.robot.positions(readings.q), readings.target)
        model = registered_robot(result.robot, similarity)
        fre = mean_distance(similarity, result.robot.positions(readings.q), readings.target)

        metrics: dict[str, float] = {
            "mean_deviation_before_mm": result.mean_deviation_before_mm,
            "mean_deviation_after_mm": result.mean_deviation_after_mm,
            "fiducial_registration_error_mm": fre,
            "n_configurations": float(data.n_configurations),
            "n_fixed_points": float(len(data.point_ids)),
            "n_fiducials": float(len(readings.q)),
            "n_calibrated_parameters": float(len(result.calibrated)),
        }
        metrics.update({f"registration_{k}": v for k, v in similarity.parameters().items()})
        for point, value in deviations_per_point(result.robot, data).items():
            metrics[f"point_{point}_mean_deviation_mm"] = value
        if result.uncertainty is not None:
            q_all = np.vstack([data.q, readings.q])
            metrics["predicted_intrinsic_position_error_mm"] = predicted_model_error(
                result.robot, q_all, result.uncertainty.covariance
            )
            metrics["noise_variance_factor"] = result.uncertainty.variance_factor
            # The same prediction with the noise the residuals show instead of the assumed one.
            metrics["predicted_intrinsic_position_error_observed_noise_mm"] = metrics[
                "predicted_intrinsic_position_error_mm"
            ] * np.sqrt(result.uncertainty.variance_factor)
            metrics["n_parameters_not_determined"] = float(
                sum(v == "not determined" for v in result.uncertainty.parameter_status().values())
            )
            metrics.update(frame_determination_counts(result.uncertainty))
        label = f"{initial.name} calibrated ({ctx.choices.get('calibration', 'calibration')}) and registered"
        ctx.log_text(
            robot_to_yaml(model, f"{label} to the frame of {reg_path.name}"), "calibrated_registered_robot.yaml"
        )
        log_calibration_artifacts(
            ctx,
            result,
            initial,
            {
                "fixed_points_csv": str(fp_path),
                "registration_csv": str(reg_path),
                "registration": similarity.parameters(),
            },
        )
        return metrics
