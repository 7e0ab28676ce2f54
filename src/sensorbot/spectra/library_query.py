"""The ``library_query`` dataset: the spectra of the spectral library a query matches."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

from sensorbot.registry import DATASET
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.library import OPERATORS, LibraryError, SpectralLibrary, resolve_url
from sensorbot.spectra.model import SpectralSet


@DATASET.register("library_query")
@declared
class LibraryQueryDataset:
    """Spectra from the spectral library matching ``where`` (``{key: value | [values] | {op: value}}``).

    ``url``: SQLAlchemy URL or SQLite path (default ``runs/library.db``); ``resample``
    ``{start, stop, step, mode, coverage}`` (cm⁻¹) when the matches have different axes; ``label_by``:
    metadata field used as label (default the stored label).
    """

    url: str | None = None
    where: Annotated[
        dict[str, Any] | None, Doc("metadata filter, e.g. {water: SW, label: [PS, PE]}; null: every spectrum")
    ] = None
    resample: Annotated[
        dict[str, Any] | None, Doc("{start, stop, step, mode, coverage} in cm^-1 when the matches have different axes")
    ] = None
    label_by: Annotated[str, Doc("metadata field used as the label")] = "label"
    limit: Annotated[int, Ge(1), Doc("at most this many spectra")] | None = None

    def check_relations(self) -> None:
        from sensorbot.spectra.readers.files import check_resample

        check_resample(self.resample)
        for key, spec in (self.where or {}).items():
            if isinstance(spec, Mapping) and set(spec) - OPERATORS:
                raise ValueError(f"parameter 'where.{key}': unknown operators {sorted(set(spec) - OPERATORS)}")

    def load(self) -> SpectralSet:
        url = resolve_url(self.url)
        if url.startswith("sqlite:///") and not Path(url.removeprefix("sqlite:///")).is_file():
            raise LibraryError(
                f"dataset.url: no spectral library at {url}; fill one with 'sensorbot experiment=library_import'"
            )
        library = SpectralLibrary(url)
        found = library.query(self.where, self.limit)
        if not found:
            raise LibraryError(f"library {library.url}: no spectrum matches {self.where}")
        for s in found:
            s.metadata["label"] = str(s.metadata.get(self.label_by, ""))
        from sensorbot.spectra.readers.base import spectra_to_set

        return spectra_to_set(found, self.resample, what=f"library query {self.where}")
