"""Experiment ``calibration_noisy``: the seed's noisy simulation (§5.6.4, Tables 5.18–5.29)."""

from __future__ import annotations

from typing import Annotated

from sensorbot.experiments.base import Experiment
from sensorbot.experiments.simulated_calibration import SimulatedCalibration
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared


@EXPERIMENT.register("calibration_noisy")
@declared
class CalibrationNoisy(SimulatedCalibration, Experiment):
    """Fixed-point calibration with uniform joint noise (±1 mrad / ±1 mm by default) and the floor."""

    revolute_noise_rad: Annotated[float, Ge(0), Unit("rad"), Doc("half-width of the uniform noise")] = 1e-3
    prismatic_noise_mm: Annotated[float, Ge(0), Unit("mm"), Doc("half-width of the uniform noise")] = 1.0
    target_intrinsic_error_mm: Annotated[float, Gt(0), Unit("mm"), Doc("log the count it needs")] | None = None
