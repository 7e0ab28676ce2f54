"""VERAX-style Raman spectrometer driver (seed §4.4.4) with python-seabreeze's interface.

The VERAX's own protocol is not public; the driver speaks :mod:`sensorbot.devices.line_protocol`
and offers python-seabreeze's ``Spectrometer`` interface (``integration_time_micros``,
``integration_time_micros_limits``, ``wavelengths()``, ``intensities(correct_dark_counts=...)``,
``spectrum()``, ``max_intensity``, ``pixels``, ``serial_number``, ``model``) plus what a Raman probe
needs: ``laser(on)``, the interlock state, ``dark()`` and ``wavenumbers()`` (Raman shift, cm⁻¹).
The commands are those of :mod:`sensorbot.devices.verax.codec`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import field
from typing import Annotated, TypeVar

import numpy as np

from sensorbot.devices.line_protocol import DeviceRefused, decode_reply, encode_line, read_array
from sensorbot.devices.link import DeviceError, DeviceTimeout, LinkParameters, SerialLink, open_link, with_retries
from sensorbot.devices.verax.codec import ERR_INTEGRATION_RANGE, FLAG_SATURATED, wavelength_to_raman_shift_cm1
from sensorbot.registry import DEVICE
from sensorbot.registry.declare import Doc, Gt, Unit, declared

log = logging.getLogger(__name__)

R = TypeVar("R")


@DEVICE.register("verax")
@declared
class VeraxSpectrometer(LinkParameters):
    """Driver of the VERAX-style spectrometer with python-seabreeze's interface (see module docstring).

    ``integration_time_us`` is set at connect (and follows :meth:`integration_time_micros`); the link
    parameters (``url``, ``timeout_s``, ``retries``, ...) are inherited from
    :class:`~sensorbot.devices.link.LinkParameters`. Damaged or missing replies are resent; a lost port
    is reopened once per command and the settings (integration time, laser) restored.
    """

    integration_time_us: Annotated[int, Gt(0), Unit("µs"), Doc("exposure of one acquisition, set at connect")] = 100_000
    link: SerialLink | None = field(init=False, default=None, repr=False)
    model: str = field(init=False, default="", repr=False)
    serial_number: str = field(init=False, default="", repr=False)
    pixels: int = field(init=False, default=0, repr=False)
    laser_nm: float = field(init=False, default=0.0, repr=False)
    integration_time_micros_limits: tuple[int, int] = field(init=False, default=(0, 0), repr=False)
    max_intensity: float = field(init=False, default=0.0, repr=False)
    last_saturated: bool = field(init=False, default=False, repr=False)
    _wavelengths: np.ndarray = field(init=False, default_factory=lambda: np.empty(0), repr=False)
    _dark: tuple[int, np.ndarray] | None = field(init=False, default=None, repr=False)
    _laser_on: bool = field(init=False, default=False, repr=False)

    def connect(self) -> None:
        self.link = open_link(self.settings)
        self._setup()

    def _setup(self) -> None:
        model, serial, pixels, laser, lo, hi, top = self.command("INFO?").split()
        self.model, self.serial_number, self.pixels, self.laser_nm = model, serial, int(pixels), float(laser)
        self.integration_time_micros_limits = (int(lo), int(hi))
        self.max_intensity = float(top)
        self._wavelengths = self._array("WL?", self.timeout_s)[0]
        self.integration_time_micros(self.integration_time_us)
        if self._laser_on:
            self.laser(True)

    def command(self, text: str) -> str:
        """One checked command; retries damaged/missing replies, reconnects once after a disconnect."""

        def once(link: SerialLink) -> str:
            link.write(encode_line(text))
            return decode_reply(link.read_until(b"\r"))

        return self._exchange(once, text)

    def _array(self, text: str, timeout_s: float) -> tuple[np.ndarray, int]:
        """The binary array answering ``text``, which the device sends after ``timeout_s`` s of integration."""
        wait_s = timeout_s + self.timeout_s

        def once(link: SerialLink) -> tuple[np.ndarray, int]:
            link.write(encode_line(text))
            deadline = time.monotonic() + wait_s
            while True:
                # Wait out the integration time, then read with the normal per-reply timeout.
                if link.peek_available(timeout_s=min(0.05, max(0.0, deadline - time.monotonic()))):
                    return read_array(link)
                if time.monotonic() > deadline:
                    raise DeviceTimeout(f"{self.url}: no reply to {text} within {wait_s:.2f} s")

        return self._exchange(once, text)

    def _exchange(self, once: Callable[[SerialLink], R], what: str) -> R:
        assert self.link is not None, "call connect() first"
        link = self.link
        return with_retries(link, lambda: once(link), what, self.retries, restore=self._setup)

    # python-seabreeze's Spectrometer interface -------------------------------------------------------
    def integration_time_micros(self, integration_time_us: int) -> None:
        lo, hi = self.integration_time_micros_limits
        if not lo <= integration_time_us <= hi:
            raise DeviceRefused(
                ERR_INTEGRATION_RANGE, f"integration time {integration_time_us} us outside [{lo}, {hi}]"
            )
        self.command(f"IT {int(integration_time_us)}")
        self.integration_time_us = int(integration_time_us)

    @property
    def minimum_integration_time_micros(self) -> int:
        return self.integration_time_micros_limits[0]

    def wavelengths(self) -> np.ndarray:
        return self._wavelengths.copy()

    def wavenumbers(self) -> np.ndarray:
        """Raman shift of each pixel, cm⁻¹ (ascending)."""
        return wavelength_to_raman_shift_cm1(self._wavelengths, self.laser_nm)

    def intensities(self, correct_dark_counts: bool = False, correct_nonlinearity: bool = False) -> np.ndarray:
        """One acquisition (counts); ``correct_dark_counts`` subtracts the last :meth:`dark` at this exposure."""
        if correct_nonlinearity:
            raise NotImplementedError("the emulated detector is linear; no nonlinearity correction exists")
        counts, flags = self._array("ACQ", self.integration_time_us * 1e-6)
        self.last_saturated = bool(flags & FLAG_SATURATED)
        if correct_dark_counts:
            if self._dark is None or self._dark[0] != self.integration_time_us:
                raise DeviceError("correct_dark_counts needs a dark() taken at the current integration time")
            counts = counts - self._dark[1]
        return counts

    def spectrum(self, correct_dark_counts: bool = False) -> np.ndarray:
        return np.vstack([self.wavelengths(), self.intensities(correct_dark_counts)])

    # Raman probe extras --------------------------------------------------------------------------------
    def dark(self) -> np.ndarray:
        """Acquire with the shutter closed and keep it for dark correction."""
        counts, _ = self._array("DARK", self.integration_time_us * 1e-6)
        self._dark = (self.integration_time_us, counts)
        return counts

    def laser(self, on: bool) -> None:
        self.command(f"LASER {'ON' if on else 'OFF'}")
        self._laser_on = on

    @property
    def interlock_closed(self) -> bool:
        return self.command("INTERLOCK?") == "CLOSED"

    def close(self) -> None:
        if self.link is not None:
            if self.link.is_open and self._laser_on:
                try:
                    self.command("LASER OFF")
                except DeviceError:
                    log.debug("laser off on close failed; closing anyway")
            self.link.close()
            self.link = None
