"""Experiments run by the Hydra app (one module per experiment); importing registers them."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
