"""VERAX-style Raman spectrometer emulator (seed §4.4.4): real spectra of the sample before its probe.

The commands are those of :mod:`sensorbot.devices.verax.codec`. Emulator-only commands (``SIM SAMPLE
<label>|NONE``, ``SIM INTERLOCK OPEN|CLOSED``) stand for the physical world: what lies in front of the
probe, and the interlock switch. The emulator serves a
real spectrum of the chosen class (one drawn per sample change) from a library file
(:func:`write_library`) or a dataset node (default: the embedded RaMPP library), resampled to its
pixel axis, scaled by integration time, with Poisson shot noise, read noise, dark counts and
saturation at ``max_intensity``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.line_protocol import break_checksum, encode_array, encode_line
from sensorbot.devices.verax.codec import (
    ERR_BAD_ARGUMENT,
    ERR_INTEGRATION_RANGE,
    ERR_INTERLOCK_OPEN,
    ERR_UNKNOWN_COMMAND,
    FLAG_LASER_OFF,
    FLAG_SATURATED,
    raman_shift_to_wavelength_nm,
)
from sensorbot.registry import DATASET, build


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
                return encode_line(f"ERR {ERR_BAD_ARGUMENT} integration time must be an integer number of microseconds")
            lo, hi = self.limits
            if not lo <= value <= hi:
                return encode_line(f"ERR {ERR_INTEGRATION_RANGE} integration time {value} us outside [{lo}, {hi}]")
            self.integration_us = value
            return encode_line("OK")
        if command == "IT?":
            return encode_line(f"OK {self.integration_us}")
        if command == "LASER" and len(words) == 2 and words[1].upper() in ("ON", "OFF"):
            if words[1].upper() == "ON" and not self.interlock_closed:
                return encode_line(f"ERR {ERR_INTERLOCK_OPEN} interlock open: laser stays off")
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
                return encode_line(f"ERR {ERR_BAD_ARGUMENT} no spectra of class {label!r} in the source")
            self._choose(label)
            return encode_line("OK")
        if command == "SIM" and len(words) == 3 and words[1].upper() == "INTERLOCK":
            self.interlock_closed = words[2].upper() == "CLOSED"
            self.laser_on = self.laser_on and self.interlock_closed
            return encode_line("OK")
        return encode_line(f"ERR {ERR_UNKNOWN_COMMAND} unknown command {line!r}")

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
