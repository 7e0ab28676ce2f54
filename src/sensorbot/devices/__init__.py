"""Serial device drivers (pyserial) and their emulators (DESIGN §6)."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
