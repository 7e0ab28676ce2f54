"""``library_import``: store the spectra of any dataset in the spectral library (seed §3.5.2.1).

Datasets that read files (``files``, ``ramanchada2``) give their spectra on their own axes
(``load_spectra``); others their loaded set. One transaction: all spectra are stored or none; content
duplicates are skipped (or refused with ``on_duplicate: error``).
"""

from __future__ import annotations

import logging
import time
from typing import Annotated, ClassVar, Literal

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.library import SpectralLibrary

log = logging.getLogger(__name__)


@EXPERIMENT.register("library_import")
@declared
class LibraryImport(Experiment):
    """Import ``dataset`` into the library at ``url`` (SQLAlchemy URL or SQLite path; default runs/library.db)."""

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
    }
    rerun_isolated = ("task.url",)

    url: str | None = None
    on_duplicate: Annotated[Literal["skip", "error"], Doc("what a content-hash duplicate does")] = "skip"
    note: Annotated[str | None, Doc("stored as metadata import_note")] = None
    raw_axes: Annotated[bool, Doc("keep each file's own axis (datasets that read files)")] = True

    def run(self, ctx: RunContext) -> dict[str, float]:
        dataset = ctx.build("dataset")
        if self.raw_axes and hasattr(dataset, "load_spectra"):
            spectra = dataset.load_spectra()
        else:
            spectra = dataset.load().spectra()
        if not spectra:
            raise ConfigError("dataset: no spectra to import")
        library = SpectralLibrary(self.url)
        start = time.perf_counter()
        report = library.import_spectra(spectra, on_duplicate=self.on_duplicate, batch_note=self.note)
        seconds = time.perf_counter() - start
        ctx.log_json(
            {
                "url": library.url,
                "n_input": report.n_input,
                "imported_ids": report.ids,
                "duplicates": [spectra[i].name for i in report.duplicates],
            },
            "library_import.json",
        )
        log.info("imported %d of %d spectra into %s", report.n_imported, report.n_input, library.url)
        return {
            "n_spectra_input": float(report.n_input),
            "n_spectra_imported": float(report.n_imported),
            "n_duplicates": float(len(report.duplicates)),
            "library_size": float(library.count()),
            "import_time_s": seconds,
        }
