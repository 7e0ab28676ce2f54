"""NDI Polaris optical tracker over the NDI Combined API (seed §4.4.7): codec, emulator and driver.

:mod:`~sensorbot.devices.polaris.codec` encodes and decodes commands and replies (the wire format),
:mod:`~sensorbot.devices.polaris.emulator` is the tracker's state machine (registered emulator
``polaris``) and :mod:`~sensorbot.devices.polaris.driver` the registered device ``polaris``.
"""

from sensorbot.devices.polaris.codec import NdiError, ToolFrame, TrackerFrame
from sensorbot.devices.polaris.driver import PolarisTracker, TrackerTool, load_tools
from sensorbot.devices.polaris.emulator import EmulatedTool, PolarisEmulator

__all__ = [
    "EmulatedTool",
    "NdiError",
    "PolarisEmulator",
    "PolarisTracker",
    "ToolFrame",
    "TrackerFrame",
    "TrackerTool",
    "load_tools",
]
