"""The RaMPP microplastics library (RaMPP, Maki-science, CC BY 4.0): sensorbot's embedded default dataset.

Three ``;``-separated wide CSVs share one axis ``WN`` (−27…3681 cm⁻¹, 1600 points): fresh-water
incubated particles (``*FW.CSV``), sea-water (``*SW.CSV``) and pristine ``References.CSV``. A column
``PS V1`` is polymer ``PS``, variant ``V1``. 129 spectra of 11 polymers, each already scaled 0..1.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
import pandas as pd

from sensorbot.registry import DATASET, INPUT_PATH
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.readers.base import PACKAGE_DATA, resolve_path
from sensorbot.spectra.readers.wide_table import WideTableReader

EMBEDDED = PACKAGE_DATA / "rampp"
WATERS = {"FW": "*FW.CSV", "SW": "*SW.CSV", "ref": "References.CSV"}


@DATASET.register("rampp")
@declared
class RamppDataset:
    """RaMPP spectra; labels = polymer, metadata ``water`` (FW/SW/ref), ``variant``, ``source``, ``name``.

    ``path`` None is the copy shipped in the package; otherwise a folder holding the three CSVs
    (absolute or relative to the repository root). ``waters`` selects FW/SW/ref (default all).
    """

    path: INPUT_PATH | None = None
    waters: Annotated[list[Literal["FW", "SW", "ref"]] | None, Doc("subset of [FW, SW, ref]; null: all")] = None

    def check_relations(self) -> None:
        if self.path is not None and not resolve_path(self.path).is_dir():
            raise ValueError(f"parameter 'path': {self.path!r} is not a folder holding the RaMPP CSVs")

    @property
    def folder(self):
        return EMBEDDED if self.path is None else resolve_path(self.path)

    def load(self) -> SpectralSet:
        reader = WideTableReader(sep=";")
        folder = self.folder
        blocks, labels, rows, axis = [], [], [], None
        for water in self.waters or list(WATERS):
            matches = sorted(folder.glob(WATERS[water]))
            if len(matches) != 1:
                raise ValueError(f"{folder}: expected one file matching {WATERS[water]!r}, found {len(matches)}")
            file = matches[0]
            w, y, names = reader.read_frame(file)
            if axis is None:
                axis = w
            elif not np.array_equal(axis, w):
                raise ValueError(f"{file}: its WN axis differs from the other RaMPP files")
            blocks.append(y.T)
            for name in names:
                polymer, _, variant = name.partition(" ")
                labels.append(polymer)
                rows.append({"source": str(file), "name": name, "water": water, "variant": variant.strip() or None})
        return SpectralSet(axis, np.vstack(blocks), np.array(labels), pd.DataFrame(rows))
