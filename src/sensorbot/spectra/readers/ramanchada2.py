"""The ramanchada2 reference-material spectra (CHARISMA project, MIT licence; ``../shared/data/ramanchada2``).

146 raw spectra (polystyrene, calcite, silicon, TiO2, Neon lamp, NIST SRM, LED) from 6 instrument
folders (provider_device+laser: B&W Tek exports and Horiba two-column files) with ``metadata.csv``
(provider, device, laser wavelength, optical path, sample code, power, replicate). The README's
sample-code groups give ``material``: S0B, S0N, S0P, S1N, Sil are silicon; sCAL/nCAL calcite; PST
polystyrene.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pandas as pd

from sensorbot.registry import DATASET, INPUT_PATH
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.model import SpectralSet, Spectrum
from sensorbot.spectra.readers.base import resolve_path, spectra_to_set
from sensorbot.spectra.readers.bwtek import BWTekReader
from sensorbot.spectra.readers.files import check_resample
from sensorbot.spectra.readers.text import HoribaReader

MATERIALS = {
    "S0B": "silicon",
    "S0N": "silicon",
    "S0P": "silicon",
    "S1N": "silicon",
    "Sil": "silicon",
    "Sil_": "silicon",
    "sCAL": "calcite",
    "nCAL": "calcite",
    "PST": "polystyrene",
    "TiO2": "TiO2",
    "Neon": "neon",
}


def material_of(sample: str) -> str:
    """Material of a ramanchada2 sample code (NIST SRMs, LEDs and unknown codes keep their code)."""
    if sample in MATERIALS:
        return MATERIALS[sample]
    if sample.startswith("NIST"):
        return "NIST_SRM"
    if sample.startswith(("LED", "NIR")):
        return "LED"
    return sample


@DATASET.register("ramanchada2")
@declared
class Ramanchada2Dataset:
    """ramanchada2 spectra with their metadata; labels from metadata column ``label_by``.

    ``materials`` / ``instruments`` (folder names such as ``ICV_BW785``) filter the files;
    ``resample`` ``{start, stop, step, mode, coverage}`` (cm⁻¹) puts them on one axis for
    :meth:`load` (the instruments' axes differ); :meth:`load_spectra` gives them as measured.
    ``calibrated``: a folder of calibrations stored by the ``instrument_calibration`` experiment; each
    spectrum's instrument group then gets its wavenumber and (``calibrated_intensity``) intensity
    calibration before resampling (metadata ``wavenumber_calibrated``/``intensity_calibrated`` say which).
    """

    path: Annotated[INPUT_PATH, Doc("folder with metadata.csv; relative to the repository root, or absolute")] = (
        "../shared/data/ramanchada2"
    )
    label_by: Annotated[str, Doc("metadata column: material, sample, instrument, laser_wl, ...")] = "material"
    materials: Annotated[list[str] | None, Doc("e.g. [polystyrene, calcite, silicon]; null: all")] = None
    instruments: Annotated[list[str] | None, Doc("folder names, e.g. [ICV_BW532, TOP_Ho633]; null: all")] = None
    resample: dict[str, Any] | None = None
    calibrated: Annotated[
        str | None,
        Doc(
            "folder of stored instrument calibrations (experiment=instrument_calibration), applied per "
            "instrument and optical path before resampling"
        ),
    ] = None
    calibrated_intensity: Annotated[bool, Doc("with calibrated: also apply the NIST SRM intensity correction")] = True

    def check_relations(self) -> None:
        folder = resolve_path(self.path)
        if self.calibrated is not None:
            self.stored_calibrations_  # noqa: B018 - reading every stored file is the check that they can be used
        if not (folder / "metadata.csv").is_file():
            raise ValueError(f"parameter 'path': {self.path!r} has no metadata.csv (looked in {folder})")
        check_resample(self.resample)

    @cached_property
    def stored_calibrations_(self) -> dict[str, Any]:
        """The calibrations stored in ``calibrated``, by group, each file validated (read once)."""
        store = resolve_path(self.calibrated, "calibrated", must_exist=False)
        if not store.is_dir():
            raise ValueError(
                f"parameter 'calibrated': {self.calibrated!r} is not a folder of stored calibrations; run "
                "experiment=instrument_calibration (task.store) first"
            )
        from sensorbot.spectra.instrument.instruments import read_store

        return read_store(store, self.calibrated_intensity)

    def table(self) -> pd.DataFrame:
        """``metadata.csv`` plus ``instrument`` (folder) and ``material``, filtered."""
        folder = resolve_path(self.path)
        table = pd.read_csv(folder / "metadata.csv", dtype=str, keep_default_na=False)
        table["instrument"] = [Path(f).parts[4] if len(Path(f).parts) > 5 else "" for f in table["filename"]]
        table["material"] = [material_of(s) for s in table["sample"]]
        for col in ("laser_wl", "laser_power_mW", "laser_power_percent", "time_ms"):
            table[col] = pd.to_numeric(table[col].replace("", np.nan))
        if self.materials is not None:
            table = table[table["material"].isin(self.materials)]
        if self.instruments is not None:
            table = table[table["instrument"].isin(self.instruments)]
        if self.label_by not in table.columns:
            raise ValueError(f"parameter 'label_by': no metadata column {self.label_by!r}; have {list(table.columns)}")
        return table.reset_index(drop=True)

    def load_spectra(self) -> list[Spectrum]:
        folder = resolve_path(self.path)
        bwtek, horiba = BWTekReader(), HoribaReader()
        spectra = []
        for row in self.table().to_dict(orient="records"):
            file = folder / row["filename"]
            reader = horiba if row["device"] == "Horiba" else bwtek
            (spectrum,) = reader.read(file)
            meta = {k: v for k, v in spectrum.metadata.items() if k not in row}
            spectrum.metadata = {**row, **meta, "source": str(file), "name": file.name}
            spectrum.metadata["label"] = str(row[self.label_by])
            spectra.append(spectrum)
        if self.calibrated is not None:
            from sensorbot.spectra.instrument.instruments import apply_calibrations

            spectra = apply_calibrations(spectra, self.stored_calibrations_)
        return spectra

    def load(self) -> SpectralSet:
        return spectra_to_set(self.load_spectra(), self.resample, what="ramanchada2 dataset")
