"""Calibrate every instrument of a set of raw spectra from its own standards, and apply stored calibrations.

Spectra are grouped by metadata (``group_by``, default instrument and optical path); in every group the
standards are chosen by metadata (``neon: {material: neon}``, ``silicon: {material: silicon}``,
``srm: {material: NIST_SRM}``). The wavenumber calibration comes from the group's Neon spectra (the one
with the most matched lines wins; the others' problems are reported) and silicon spectra; a group
without a Neon spectrum takes the calibration of another group of the same instrument (same
spectrometer, another objective) when ``share_wavenumber`` is on, zeroed on its own silicon spectra.
With ``zero_by`` (metadata keys naming one laser, e.g. ``[instrument]``), the silicon zero is pooled: every
group of one laser gets ``silicon_shift`` minus the median of the silicon positions that all of them
measured, each on its own Neon-corrected axis. The zero error left after the Neon fit is the laser
wavelength's, one number for every optical path the laser feeds, while a single path's silicon band
also moves with that path's focus and sample (on the ramanchada2 B&W Tek 785 nm the three objectives'
silicon bands spread over 0.8 cm⁻¹ on one Neon axis, their polystyrene bands over 0.1 cm⁻¹).
The intensity calibration needs the group's own SRM spectrum (the response depends on the optical
path), recorded with the point spacing of the Neon spectrum that calibrated the group (another spacing is
another grating or detector setting). Calibrations are stored as JSON, ``<group>.wavenumber.json`` and
``<group>.intensity.json`` (group = the ``group_by`` values joined by ``_``), which
:func:`read_store` reads back and :func:`apply_calibrations` applies (the datasets' ``calibrated`` option).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorbot.paths import write_atomic
from sensorbot.spectra.instrument.intensity_calibration import (
    IntensityCalibration,
    IntensitySettings,
    calibrate_intensity,
)
from sensorbot.spectra.instrument.stored import (
    StoredCalibrationError,
    digest,
    read_stored_digest,
    store_lock,
)
from sensorbot.spectra.instrument.wavenumber_calibration import (
    StandardError,
    WavenumberCalibration,
    WavenumberSettings,
    calibrate_wavenumber,
    zero_on_silicon,
)
from sensorbot.spectra.model import Spectrum

log = logging.getLogger(__name__)


def matches(metadata: Mapping[str, Any], selection: Mapping[str, Any]) -> bool:
    """Whether ``metadata`` has every ``key: value`` (or ``key: [values]``) of ``selection`` (as strings)."""
    for key, wanted in selection.items():
        values = wanted if isinstance(wanted, list | tuple) else [wanted]
        if str(metadata.get(key, "")) not in {str(v) for v in values}:
            return False
    return True


def group_name(metadata: Mapping[str, Any], group_by: Sequence[str]) -> str:
    return "_".join(str(metadata.get(k, "")) for k in group_by)


def spectrum_name(spectrum: Spectrum) -> str:
    return str(spectrum.metadata.get("source") or spectrum.metadata.get("name") or "spectrum")


def point_spacing(spectrum: Spectrum) -> float:
    """Median spacing of the spectrum's axis as recorded (cm⁻¹ per point)."""
    return float(np.median(np.abs(np.diff(spectrum.wavenumbers))))


@dataclass
class GroupCalibration:
    """The calibrations of one group and what happened on the way (``notes``: one line per problem)."""

    group: str
    instrument: str
    laser_nm: float
    wavenumber: WavenumberCalibration | None = None
    wavenumber_from: str = ""
    zero_from: list[str] = field(default_factory=list)
    intensity: IntensityCalibration | None = None
    notes: list[str] = field(default_factory=list)

    def report(self) -> dict[str, Any]:
        w, i = self.wavenumber, self.intensity
        return {
            "group": self.group,
            "instrument": self.instrument,
            "laser_nm": self.laser_nm,
            "wavenumber_from": self.wavenumber_from,
            "neon_file": Path(w.neon_file).name if w else "",
            "n_lines_used": sum(bool(r["used"]) for r in w.lines) if w else 0,
            "neon_rms_residual_cm1": w.rms_residual if w else float("nan"),
            "n_windows": len(w.windows) if w else 0,
            "neon_loo_rms_global_cm1": w.loo_rms.get("global", float("nan")) if w else float("nan"),
            "neon_loo_rms_windows_cm1": w.loo_rms.get("windows", float("nan")) if w else float("nan"),
            "silicon_offset_cm1": w.silicon_offset if w else float("nan"),
            "n_silicon": len(w.silicon) if w else 0,
            "silicon_zero_from": ",".join(self.zero_from),
            "srm": i.srm if i else "",
            "srm_file": Path(i.srm_file).name if i else "",
            "notes": " | ".join(self.notes),
        }


def calibrate_groups(
    spectra: Sequence[Spectrum],
    group_by: Sequence[str] = ("instrument", "OP"),
    neon: Mapping[str, Any] | None = None,
    silicon: Mapping[str, Any] | None = None,
    srm: Mapping[str, Any] | None = None,
    wavenumber: WavenumberSettings | None = None,
    intensity: IntensitySettings | None = None,
    share_wavenumber: bool = True,
    zero_by: Sequence[str] | None = None,
) -> dict[str, GroupCalibration]:
    """Calibrate every group of ``spectra`` (module docs); groups without any standard are left out."""
    neon = neon if neon is not None else {"material": "neon"}
    silicon = silicon if silicon is not None else {"material": "silicon"}
    srm = srm if srm is not None else {"material": "NIST_SRM"}
    groups: dict[str, list[Spectrum]] = {}
    for s in spectra:
        groups.setdefault(group_name(s.metadata, group_by), []).append(s)
    for name, members in groups.items():
        missing = [k for k in zero_by or () if k not in members[0].metadata]
        if missing:
            raise ValueError(
                f"zero_by: group {name} has no metadata {missing} (its keys: {sorted(members[0].metadata)})"
            )
    result: dict[str, GroupCalibration] = {}
    zeroed_on_own: set[str] = set()  # the groups whose silicon offset comes from their own silicon spectra
    silicons_of: dict[str, list[tuple[np.ndarray, np.ndarray, str]]] = {}
    spacing: dict[str, float] = {}  # point spacing of the Neon spectrum that calibrated each group
    for name, members in sorted(groups.items()):
        first = members[0].metadata
        calib = GroupCalibration(name, str(first.get("instrument", "")), float(first.get("laser_wl", "nan")))
        silicons = [(s.wavenumbers, s.intensities, spectrum_name(s)) for s in members if matches(s.metadata, silicon)]
        silicons_of[name] = silicons
        fits = []
        for s in (m for m in members if matches(m.metadata, neon)):
            try:
                fits.append(
                    calibrate_wavenumber(
                        (s.wavenumbers, s.intensities, spectrum_name(s)), calib.laser_nm, silicons, wavenumber, name
                    )
                )
            except StandardError as exc:
                calib.notes.append(str(exc))
        if fits:
            calib.wavenumber = max(fits, key=lambda c: (sum(bool(r["used"]) for r in c.lines), -c.rms_residual))
            lamp = next(m for m in members if spectrum_name(m) == calib.wavenumber.neon_file)
            spacing[name] = point_spacing(lamp)
            calib.wavenumber_from = name
            if silicons:
                zeroed_on_own.add(name)
        result[name] = calib
    if share_wavenumber:
        for calib in result.values():
            if calib.wavenumber is None:
                donors = [
                    c for c in result.values() if c.instrument == calib.instrument and c.wavenumber_from == c.group
                ]
                if donors:
                    own = silicons_of.get(calib.group, [])
                    donor = donors[0].wavenumber
                    try:
                        calib.wavenumber = zero_on_silicon(donor, own, wavenumber) if own else donor
                        if own:
                            zeroed_on_own.add(calib.group)
                    except StandardError as exc:
                        calib.notes.append(str(exc))
                        calib.wavenumber = donor
                    calib.wavenumber_from = donors[0].group
                    spacing[calib.group] = spacing[donors[0].group]
    if zero_by is not None:
        laser = {name: group_name(members[0].metadata, zero_by) for name, members in groups.items()}
        pool_zeros(result, laser, zeroed_on_own, (wavenumber or WavenumberSettings()).silicon_shift)
    for name, members in sorted(groups.items()):
        calib = result[name]
        for s in (m for m in members if matches(m.metadata, srm)):
            axis, y = s.wavenumbers, s.intensities
            if calib.wavenumber:
                axis, y = calib.wavenumber.calibrate_spectrum(axis, y)
            if calib.wavenumber is None:
                calib.notes.append(f"{spectrum_name(s)}: intensity calibrated on the uncalibrated axis")
            try:
                calib.intensity = calibrate_intensity(
                    axis,
                    y,
                    calib.laser_nm,
                    spectrum_name(s),
                    settings=intensity,
                    instrument=name,
                    spacing=point_spacing(s),
                    lamp_spacing=spacing.get(name),
                )
                break
            except StandardError as exc:
                calib.notes.append(str(exc))
    return {k: v for k, v in result.items() if v.wavenumber is not None or v.intensity is not None or v.notes}


def pool_zeros(
    result: Mapping[str, GroupCalibration],
    laser: Mapping[str, str],
    zeroed_on_own: set[str],
    silicon_shift: float,
) -> None:
    """Give all calibrated groups of one ``laser`` key the zero of the silicon positions of those among them
    in ``zeroed_on_own`` (module docs); each group's ``zero_from`` lists the groups whose silicon set it."""
    pools: dict[str, list[str]] = {}
    for name, calib in result.items():
        if calib.wavenumber is not None:
            pools.setdefault(laser[name], []).append(name)
    for names in pools.values():
        # a group that kept its donor's zero (no silicon of its own) measured nothing to pool
        measured = [n for n in names if n in zeroed_on_own]
        if not measured:
            continue
        positions = [f["position"] for n in measured for f in result[n].wavenumber.silicon]
        offset = float(silicon_shift - np.median(positions))
        for n in names:
            result[n].wavenumber = replace(result[n].wavenumber, silicon_offset=offset)
            result[n].zero_from = measured


def store(calibrations: Mapping[str, GroupCalibration], folder: Path) -> list[Path]:
    """Write every calibration as ``<group>.wavenumber.json`` / ``<group>.intensity.json``; the paths.

    Each file is replaced whole (:func:`sensorbot.paths.write_atomic`), under the folder's lock
    (:func:`stored.store_lock`: concurrent runs write one after the other). A group's files are replaced as a
    set: a file of that group which this calibration does not produce (an SRM refused this time) is removed,
    so that :func:`apply_calibrations` never pairs it with the new wavenumber calibration it was not made on
    (the run that wrote it keeps it among its artifacts), and the intensity curve records the digest of the
    wavenumber file written with it, which :func:`read_store` checks (a run killed between the two writes
    leaves a pair that is refused, not applied). Files of groups not in ``calibrations`` are left as they are."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    with store_lock(folder):
        for name, calib in calibrations.items():
            wave = calib.wavenumber.to_json() if calib.wavenumber is not None else None
            curve = calib.intensity
            if curve is not None:
                curve = replace(curve, wavenumber_digest=digest(wave) if wave is not None else None)
            for kind, text in (("wavenumber", wave), ("intensity", curve.to_json() if curve else None)):
                path = folder / f"{name}.{kind}.json"
                if text is None:
                    path.unlink(missing_ok=True)
                    continue
                write_atomic(path, text)
                paths.append(path)
    return paths


#: A group's stored calibrations: its wavenumber calibration and its intensity curve, either may be absent.
Stored = tuple[WavenumberCalibration | None, IntensityCalibration | None]


def read_store(folder: Path, intensity: bool = True) -> dict[str, Stored]:
    """Every group's stored calibrations in ``folder`` (``intensity``: its intensity curve too), each file
    validated (:func:`stored.read_stored`), by group name. An intensity curve must have been stored with the
    wavenumber file beside it (its ``wavenumber_digest``), or without one if there is none: otherwise the
    pair is a :class:`stored.StoredCalibrationError` naming both files."""
    waves = {p.name.removesuffix(".wavenumber.json"): p for p in folder.glob("*.wavenumber.json")}
    curves = {p.name.removesuffix(".intensity.json"): p for p in folder.glob("*.intensity.json")} if intensity else {}
    out: dict[str, Stored] = {}
    for name in sorted(waves.keys() | curves.keys()):
        wave, wave_digest = read_stored_digest(WavenumberCalibration, waves[name]) if name in waves else (None, None)
        curve = IntensityCalibration.load(curves[name]) if name in curves else None
        if curve is not None and curve.wavenumber_digest != wave_digest:
            beside = f"the wavenumber calibration {waves[name]}" if name in waves else "no wavenumber calibration"
            made = "on another" if curve.wavenumber_digest else "without a"
            raise StoredCalibrationError(
                f"{curves[name]}: this intensity curve was stored {made} wavenumber calibration, but lies beside "
                f"{beside} (a run stopped between writing them, or files copied from two runs); run "
                "instrument_calibration again with this folder as task.store"
            )
        out[name] = (wave, curve)
    return out


def apply_calibrations(
    spectra: Sequence[Spectrum], stored: Mapping[str, Stored], group_by: Sequence[str] = ("instrument", "OP")
) -> list[Spectrum]:
    """The spectra with their group's ``stored`` calibrations (:func:`read_store`) applied (metadata
    ``wavenumber_calibrated`` and ``intensity_calibrated`` say which); spectra of groups without a stored
    calibration pass unchanged."""
    out = []
    for s in spectra:
        wavenumber, response = stored.get(group_name(s.metadata, group_by), (None, None))
        axis, y = s.wavenumbers, s.intensities
        meta = dict(s.metadata)
        meta["wavenumber_calibrated"] = wavenumber is not None
        if wavenumber is not None:
            axis, y = wavenumber.calibrate_spectrum(axis, y)
        meta["intensity_calibrated"] = response is not None
        if response is not None:
            axis, y = response.apply(axis, y)
        out.append(Spectrum(np.asarray(axis), np.asarray(y), meta))
    return out
