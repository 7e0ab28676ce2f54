"""Experiment ``calibration_noisy``: the seed's noisy simulation (§5.6.4, Tables 5.18–5.29)."""

from __future__ import annotations

from sensorbot.calibration.simulated_experiment import SimulatedCalibration
from sensorbot.experiments.base import Experiment
from sensorbot.registry import EXPERIMENT


@EXPERIMENT.register("calibration_noisy")
class CalibrationNoisy(SimulatedCalibration, Experiment):
    """Fixed-point calibration with uniform joint noise (±1 mrad / ±1 mm by default) and the floor."""
