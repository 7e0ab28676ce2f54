"""Fixed-point kinematic calibration, identifiability, registration, simulation (seed ch. 5)."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
