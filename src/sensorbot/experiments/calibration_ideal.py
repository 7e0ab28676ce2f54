"""Experiment ``calibration_ideal``: the seed's ideal simulation (§5.6.3, Tables 5.6–5.17)."""

from __future__ import annotations

from sensorbot.calibration.simulated_experiment import SimulatedCalibration
from sensorbot.experiments.base import Experiment
from sensorbot.registry import EXPERIMENT


@EXPERIMENT.register("calibration_ideal")
class CalibrationIdeal(SimulatedCalibration, Experiment):
    """Fixed-point calibration from noise-free joint readings; the error should vanish."""

    def __init__(
        self,
        protocols: dict[str, dict[str, int]] | None = None,
        fixed_points: int | None = None,
        configurations_per_point: int | None = None,
        fixed_points_mm: list[list[float]] | None = None,
        n_registration_points: int = 7,
        n_evaluation_configurations: int = 1000,
        min_separation_mm: float = 10.0,
        confidence: float = 0.95,
    ) -> None:
        super().__init__(
            revolute_noise_rad=0.0,
            prismatic_noise_mm=0.0,
            protocols=protocols,
            fixed_points=fixed_points,
            configurations_per_point=configurations_per_point,
            fixed_points_mm=fixed_points_mm,
            n_registration_points=n_registration_points,
            n_evaluation_configurations=n_evaluation_configurations,
            min_separation_mm=min_separation_mm,
            confidence=confidence,
        )
