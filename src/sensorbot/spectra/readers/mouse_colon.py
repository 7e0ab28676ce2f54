"""Mouse colon tissue spectra (GPL-3.0; ``../shared/data/mice_colon``), read with the pure-Python ``rdata``.

``DATA_dp_wc_bc.RData`` holds a list ``DATA.c``: ``DATA.m`` 753 mean spectra × 696 points (400–1790
cm⁻¹, step 2; despiked, wavenumber-calibrated, baseline-corrected), ``Bewertung.m`` a 753×2 array
stored column-major (column 0 the coarse label Normal/Adenom/Karzinom/Hp, column 1 the pathology
detail), ``NAME.m`` the spectrum names (``M10_R1_I_001`` → mouse ``M10``) and ``Tissue.m``.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
import pandas as pd

from sensorbot.registry import DATASET, INPUT_PATH
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.readers.base import SpectrumFileError, resolve_path

DEFAULT_FILE = "../shared/data/mice_colon/DATA_dp_wc_bc.RData"


@DATASET.register("mouse_colon")
@declared
class MouseColonDataset:
    """Mouse colon spectra: labels = coarse class; metadata ``mouse``, ``detail``, ``tissue``, ``name``.

    ``classes`` keeps only those coarse classes (e.g. ``[Normal, Adenom, Karzinom]``).
    """

    path: Annotated[INPUT_PATH, Doc("relative to the repository root, or absolute")] = DEFAULT_FILE
    classes: Annotated[list[str] | None, Doc("classes to keep, e.g. [Normal, Adenom, Karzinom] to drop Hp")] = None

    def check_relations(self) -> None:
        if not resolve_path(self.path).is_file():
            raise ValueError(f"parameter 'path': {self.path!r} is not an .RData file")

    def load(self) -> SpectralSet:
        import rdata

        file = resolve_path(self.path)
        try:
            root = rdata.read_rda(file)["DATA.c"]
            data = root["DATA.m"]
            n = data.shape[0]
            rating = np.asarray(root["Bewertung.m"], dtype=str).reshape(2, n)  # column-major 753 x 2
            names = np.asarray(root["NAME.m"], dtype=str)
            tissue = np.asarray(root["Tissue.m"], dtype=str)
        except (KeyError, ValueError, TypeError) as exc:
            raise SpectrumFileError(file, f"not the expected mouse colon RData layout ({exc})") from None
        axis = np.asarray(data.coords[data.dims[1]].values, dtype=np.float64)
        meta = pd.DataFrame(
            {
                "name": names,
                "mouse": [name.split("_", 1)[0] for name in names],
                "detail": rating[1],
                "tissue": tissue,
                "source": file.name,
            }
        )
        result = SpectralSet(axis, np.asarray(data.values, dtype=np.float64), rating[0], meta)
        if self.classes is not None:
            result = result.subset(np.isin(result.labels, self.classes))
        return result
