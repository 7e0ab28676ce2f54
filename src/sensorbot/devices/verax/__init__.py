"""VERAX-style Raman spectrometer (seed §4.4.4: 785 nm laser, fibre probe): codec, emulator and driver.

:mod:`~sensorbot.devices.verax.codec` holds the commands' codes and the Raman-shift axis,
:mod:`~sensorbot.devices.verax.emulator` serves real spectra (registered emulator ``verax``) and
:mod:`~sensorbot.devices.verax.driver` is the registered device ``verax``.
"""

from sensorbot.devices.verax.codec import raman_shift_to_wavelength_nm, wavelength_to_raman_shift_cm1
from sensorbot.devices.verax.driver import VeraxSpectrometer
from sensorbot.devices.verax.emulator import VeraxEmulator, write_library

__all__ = [
    "VeraxEmulator",
    "VeraxSpectrometer",
    "raman_shift_to_wavelength_nm",
    "wavelength_to_raman_shift_cm1",
    "write_library",
]
