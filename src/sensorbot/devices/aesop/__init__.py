"""AESOP 1000-style positioning robot (seed §4.4.2, §5.6.2.1): codec, emulator and driver.

:mod:`~sensorbot.devices.aesop.codec` holds the commands' codes and joint-value format,
:mod:`~sensorbot.devices.aesop.emulator` moves a DH robot within its limits (registered emulator
``aesop``) and :mod:`~sensorbot.devices.aesop.driver` is the registered device ``aesop``.
"""

from sensorbot.devices.aesop.driver import AesopRobot
from sensorbot.devices.aesop.emulator import AesopEmulator

__all__ = ["AesopEmulator", "AesopRobot"]
