"""Experiment ``calibration_ideal``: the seed's ideal simulation (§5.6.3, Tables 5.6–5.17)."""

from __future__ import annotations

from sensorbot.experiments.base import Experiment
from sensorbot.experiments.simulated_calibration import SimulatedCalibration
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import declared


@EXPERIMENT.register("calibration_ideal")
@declared
class CalibrationIdeal(SimulatedCalibration, Experiment):
    """Fixed-point calibration from noise-free joint readings; the error should vanish."""

    revolute_noise_rad = 0.0
    prismatic_noise_mm = 0.0
    target_intrinsic_error_mm = None
