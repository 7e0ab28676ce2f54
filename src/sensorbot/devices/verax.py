"""VERAX-style Raman spectrometer (seed §4.4.4: 785 nm laser, fibre probe): driver and emulator.

The VERAX's own protocol is not public; the driver speaks :mod:`sensorbot.devices.line_protocol`
and offers python-seabreeze's ``Spectrometer`` interface (``integration_time_micros``,
``integration_time_micros_limits``, ``wavelengths()``, ``intensities(correct_dark_counts=...)``,
``spectrum()``, ``max_intensity``, ``pixels``, ``serial_number``, ``model``) plus what a Raman probe
needs: ``laser(on)``, the interlock state, ``dark()`` and ``wavenumbers()`` (Raman shift, cm⁻¹).

Commands: ``INFO?``, ``IT <µs>``, ``IT?``, ``LASER ON|OFF``, ``LASER?``, ``INTERLOCK?``, ``WL?``
(wavelengths, nm), ``ACQ`` (laser spectrum), ``DARK`` (shutter closed). ``ACQ``/``DARK`` answer after
the integration time with a binary array; flag bit 0 = saturated, bit 1 = laser was off.
Errors: 1 unknown command, 2 integration time out of range, 3 bad argument, 4 interlock open.

Emulator-only commands (``SIM SAMPLE <label>|NONE``, ``SIM INTERLOCK OPEN|CLOSED``) stand for the
physical world: what lies in front of the probe, and the interlock switch. The emulator serves a
real spectrum of the chosen class (one drawn per sample change) from a library file
(:func:`write_library`) or a dataset node (default: the embedded RaMPP library), resampled to its
pixel axis, scaled by integration time, with Poisson shot noise, read noise, dark counts and
saturation at ``max_intensity``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.line_protocol import (
    DeviceRefused,
    break_checksum,
    decode_reply,
    encode_array,
    encode_line,
    read_array,
)
from sensorbot.devices.link import DeviceDisconnected, DeviceError, DeviceTimeout, ProtocolError, SerialLink, open_link
from sensorbot.registry import DATASET, DEVICE, build

log = logging.getLogger(__name__)

FLAG_SATURATED, FLAG_LASER_OFF = 0x01, 0x02


def raman_shift_to_wavelength_nm(shift_cm1: np.ndarray, laser_nm: float) -> np.ndarray:
    return 1e7 / (1e7 / laser_nm - np.asarray(shift_cm1, dtype=float))


def wavelength_to_raman_shift_cm1(wavelength_nm: np.ndarray, laser_nm: float) -> np.ndarray:
    return 1e7 / laser_nm - 1e7 / np.asarray(wavelength_nm, dtype=float)


# ------------------------------------------------------------------------------------------- emulator


def write_library(path: str | Path, wavenumbers: np.ndarray, intensities: np.ndarray, labels: np.ndarray) -> Path:
    """Save a spectral library (axis cm⁻¹, spectra (n, p), labels (n,)) for :class:`VeraxEmulator`."""
    path = Path(path)
    np.savez(path, wavenumbers=wavenumbers, intensities=intensities, labels=np.asarray(labels, dtype=str))
    return path


def _load_library(
    library_npz: str | None, source: Mapping[str, Any] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(axis, spectra, labels): from a file written by :func:`write_library`, else from a dataset node.

    The file is the fast path: building a dataset imports the spectra package (and with it MLflow and
    scikit-learn), which costs the emulator process seconds at start.
    """
    if library_npz is not None:
        with np.load(library_npz) as data:
            return data["wavenumbers"], data["intensities"], data["labels"]
    data = build(DATASET, dict(source or {"name": "rampp"}), where="source").load()
    return data.wavenumbers, data.intensities, data.labels


@emulator("verax")
class VeraxEmulator(EmulatedDevice):
    """A Raman spectrometer serving real spectra of the sample in front of its probe."""

    def __init__(
        self,
        pixels: int = 1024,
        shift_start_cm1: float = 200.0,
        shift_stop_cm1: float = 3200.0,
        laser_nm: float = 785.0,
        min_integration_us: int = 1000,
        max_integration_us: int = 60_000_000,
        max_intensity: float = 65535.0,
        dark_level: float = 1000.0,
        read_noise: float = 4.0,
        peak_counts_per_s: float = 200_000.0,
        library_npz: str | None = None,
        source: Mapping[str, Any] | None = None,
        sample: str | None = None,
        interlock_closed: bool = True,
        seed: int = 0,
        serial: str = "VRX-EMU-1",
    ) -> None:
        self.shift = np.linspace(shift_start_cm1, shift_stop_cm1, pixels)
        self.laser_nm = laser_nm
        self.limits = (min_integration_us, max_integration_us)
        self.max_intensity = max_intensity
        self.dark_level = dark_level
        self.read_noise = read_noise
        self.peak_counts_per_s = peak_counts_per_s
        self.rng = np.random.default_rng(seed)
        # A fixed per-pixel dark pattern, as a real CCD has.
        self.dark_pattern = dark_level + self.rng.normal(0, 0.02 * dark_level, pixels)
        axis, spectra, labels = _load_library(library_npz, source)
        self.library = {
            label: np.vstack([np.interp(self.shift, axis, row) for row in spectra[labels == label]])
            for label in np.unique(labels)
        }
        self._choose(sample)
        self.interlock_closed = interlock_closed
        self.laser_on = False
        self.integration_us = 100_000
        self.serial = serial
        self._buffer = bytearray()
        self._pending: list[tuple[float, bytes]] = []

    def _choose(self, label: str | None) -> None:
        """Put ``label`` in front of the probe: one of its spectra, kept until the sample changes."""
        self.sample = label
        if label is None:
            self._shape = np.zeros_like(self.shift)
        else:
            spectra = self.library[label]
            self._shape = np.clip(spectra[self.rng.integers(len(spectra))], 0, None)

    def _signal(self) -> np.ndarray:
        return self._shape * self.peak_counts_per_s if self.laser_on else np.zeros_like(self.shift)

    def _acquire(self, dark: bool) -> bytes:
        t = self.integration_us * 1e-6
        electrons = (0.0 if dark else 1.0) * self._signal() * t
        counts = self.dark_pattern + self.rng.poisson(electrons) + self.rng.normal(0, self.read_noise, electrons.shape)
        saturated = bool(np.any(counts >= self.max_intensity))
        flags = (FLAG_SATURATED if saturated else 0) | (FLAG_LASER_OFF if dark or not self.laser_on else 0)
        return encode_array(np.clip(counts, 0, self.max_intensity), flags)

    def feed(self, data: bytes, now: float) -> list[bytes]:
        self._buffer += data
        replies = []
        while (end := self._buffer.find(b"\r")) >= 0:
            line = bytes(self._buffer[:end]).decode("ascii", errors="replace").strip()
            del self._buffer[: end + 1]
            reply = self._handle(line.split("*", 1)[0], now)
            if reply is not None:
                replies.append(reply)
        return replies

    def _handle(self, line: str, now: float) -> bytes | None:
        words = line.split()
        command = words[0].upper() if words else ""
        if command == "INFO?":
            lo, hi = self.limits
            values = f"VERAX {self.serial} {len(self.shift)} {self.laser_nm} {lo} {hi} {self.max_intensity}"
            return encode_line(f"OK {values}")
        if command == "IT" and len(words) == 2:
            try:
                value = int(words[1])
            except ValueError:
                return encode_line("ERR 3 integration time must be an integer number of microseconds")
            if not self.limits[0] <= value <= self.limits[1]:
                return encode_line(f"ERR 2 integration time {value} us outside [{self.limits[0]}, {self.limits[1]}]")
            self.integration_us = value
            return encode_line("OK")
        if command == "IT?":
            return encode_line(f"OK {self.integration_us}")
        if command == "LASER" and len(words) == 2 and words[1].upper() in ("ON", "OFF"):
            if words[1].upper() == "ON" and not self.interlock_closed:
                return encode_line("ERR 4 interlock open: laser stays off")
            self.laser_on = words[1].upper() == "ON"
            return encode_line("OK")
        if command == "LASER?":
            return encode_line(f"OK {'ON' if self.laser_on else 'OFF'}")
        if command == "INTERLOCK?":
            return encode_line(f"OK {'CLOSED' if self.interlock_closed else 'OPEN'}")
        if command == "WL?":
            return encode_array(raman_shift_to_wavelength_nm(self.shift, self.laser_nm))
        if command in ("ACQ", "DARK"):
            self._pending.append((now + self.integration_us * 1e-6, self._acquire(dark=command == "DARK")))
            return None
        if command == "SIM" and len(words) == 3 and words[1].upper() == "SAMPLE":
            label = None if words[2].upper() == "NONE" else words[2]
            if label is not None and label not in self.library:
                return encode_line(f"ERR 3 no spectra of class {label!r} in the source")
            self._choose(label)
            return encode_line("OK")
        if command == "SIM" and len(words) == 3 and words[1].upper() == "INTERLOCK":
            self.interlock_closed = words[2].upper() == "CLOSED"
            self.laser_on = self.laser_on and self.interlock_closed
            return encode_line("OK")
        return encode_line(f"ERR 1 unknown command {line!r}")

    def poll(self, now: float) -> list[bytes]:
        due = [reply for at, reply in self._pending if at <= now]
        self._pending = [(at, reply) for at, reply in self._pending if at > now]
        return due

    def poll_interval_s(self) -> float | None:
        if not self._pending:
            return None
        return max(0.0, min(at for at, _ in self._pending) - time.monotonic())

    def break_checksum(self, message: bytes) -> bytes:
        return break_checksum(message)

    def on_disconnect(self) -> None:
        self._buffer.clear()
        self._pending.clear()


# --------------------------------------------------------------------------------------------- driver


@DEVICE.register("verax")
class VeraxSpectrometer:
    """Driver of the VERAX-style spectrometer with python-seabreeze's interface (see module docstring)."""

    def __init__(
        self,
        url: str = "",
        integration_time_us: int = 100_000,
        timeout_s: float = 0.5,
        retries: int = 3,
        reconnect_attempts: int = 8,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
    ) -> None:
        if integration_time_us <= 0:
            raise ValueError(f"integration_time_us must be > 0, got {integration_time_us}")
        self.url = url
        self.integration_time_us = integration_time_us
        self.timeout_s = timeout_s
        self.retries = retries
        self.reconnect_attempts = reconnect_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.link: SerialLink | None = None
        self.model = ""
        self.serial_number = ""
        self.pixels = 0
        self.laser_nm = 0.0
        self.integration_time_micros_limits = (0, 0)
        self.max_intensity = 0.0
        self.last_saturated = False
        self._wavelengths = np.empty(0)
        self._dark: tuple[int, np.ndarray] | None = None
        self._laser_on = False

    def connect(self) -> None:
        self.link = open_link(self)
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
        return self._retry(lambda: self._command_once(text), text)

    def _command_once(self, text: str) -> str:
        assert self.link is not None, "call connect() first"
        self.link.write(encode_line(text))
        return decode_reply(self.link.read_until(b"\r"))

    def _array(self, text: str, timeout_s: float) -> tuple[np.ndarray, int]:
        def once() -> tuple[np.ndarray, int]:
            assert self.link is not None, "call connect() first"
            self.link.write(encode_line(text))
            deadline = time.monotonic() + timeout_s + self.timeout_s
            while True:
                # Wait out the integration time, then read with the normal per-reply timeout.
                if self.link.peek_available(timeout_s=min(0.05, max(0.0, deadline - time.monotonic()))):
                    return read_array(self.link)
                if time.monotonic() > deadline:
                    raise DeviceTimeout(f"{self.url}: no reply to {text} within {timeout_s + self.timeout_s:.2f} s")

        return self._retry(once, text)

    def _retry(self, action, what: str):  # type: ignore[no-untyped-def]
        assert self.link is not None, "call connect() first"
        last: DeviceError | None = None
        reconnected = False
        for _ in range(self.retries + 1):
            try:
                return action()
            except (ProtocolError, DeviceTimeout) as exc:
                last = exc
                time.sleep(min(0.02, self.timeout_s))
                self.link.discard_input()
            except DeviceDisconnected as exc:
                if reconnected:
                    raise
                last, reconnected = exc, True
                self.link.reconnect()
                self._setup()
        raise DeviceTimeout(f"{what}: no valid reply after {self.retries + 1} tries ({last})")

    # python-seabreeze's Spectrometer interface -------------------------------------------------------
    def integration_time_micros(self, integration_time_us: int) -> None:
        lo, hi = self.integration_time_micros_limits
        if not lo <= integration_time_us <= hi:
            raise DeviceRefused(2, f"integration time {integration_time_us} us outside [{lo}, {hi}]")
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
