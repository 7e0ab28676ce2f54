"""VERAX-style Raman spectrometer (seed §4.4.4: 785 nm laser, fibre probe): its commands, codes and axis.

The VERAX's own protocol is not public; driver and emulator speak :mod:`sensorbot.devices.line_protocol`
(checked text lines, binary arrays).

Commands: ``INFO?``, ``IT <µs>``, ``IT?``, ``LASER ON|OFF``, ``LASER?``, ``INTERLOCK?``, ``WL?``
(wavelengths, nm), ``ACQ`` (laser spectrum), ``DARK`` (shutter closed). ``ACQ``/``DARK`` answer after
the integration time with a binary array; flag bit 0 = saturated, bit 1 = laser was off.
Errors: 1 unknown command, 2 integration time out of range, 3 bad argument, 4 interlock open.
"""

from __future__ import annotations

import numpy as np

FLAG_SATURATED, FLAG_LASER_OFF = 0x01, 0x02
"""Flag bits of an ``ACQ``/``DARK`` array: a pixel reached the detector's full scale; the laser was off."""

ERR_UNKNOWN_COMMAND, ERR_INTEGRATION_RANGE, ERR_BAD_ARGUMENT, ERR_INTERLOCK_OPEN = 1, 2, 3, 4
"""The ``ERR <code>`` codes of the commands."""


def raman_shift_to_wavelength_nm(shift_cm1: np.ndarray, laser_nm: float) -> np.ndarray:
    """Wavelengths (nm) of Raman shifts (cm⁻¹) from a laser at ``laser_nm``."""
    return 1e7 / (1e7 / laser_nm - np.asarray(shift_cm1, dtype=float))


def wavelength_to_raman_shift_cm1(wavelength_nm: np.ndarray, laser_nm: float) -> np.ndarray:
    """Raman shifts (cm⁻¹) of wavelengths (nm) from a laser at ``laser_nm``."""
    return 1e7 / laser_nm - 1e7 / np.asarray(wavelength_nm, dtype=float)
