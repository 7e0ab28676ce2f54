"""Image guidance: probe tracking, fiducial registration, OpenIGTLink, scan sessions (seed ch. 4)."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
