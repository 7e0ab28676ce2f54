"""MicroScribe-style 5-joint encoder arm (the seed's tracking arm, §4.4.1): codec, emulator and driver.

:mod:`~sensorbot.devices.microscribe.codec` encodes and decodes packets and replies (the protocol),
:mod:`~sensorbot.devices.microscribe.emulator` is an arm following a trajectory (registered emulator
``microscribe``) and :mod:`~sensorbot.devices.microscribe.driver` the registered device ``microscribe``.
"""

from sensorbot.devices.microscribe.codec import ArmPacket
from sensorbot.devices.microscribe.driver import ArmSample, MicroScribeArm
from sensorbot.devices.microscribe.emulator import MicroScribeEmulator

__all__ = ["ArmPacket", "ArmSample", "MicroScribeArm", "MicroScribeEmulator"]
