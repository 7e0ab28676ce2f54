"""Kinematics: DH robot models, batched forward kinematics, Jacobians, inverse kinematics."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
