"""``library_query``: query the spectral library by metadata and export the result (seed §3.5.2.1).

The query is the ``library_query`` dataset (``dataset.where``: ``{key: value | [values] | {op: value}}``);
any other dataset works too. The matches are written as a wide table with a metadata header block
(tab or CSV, for SPSS/Excel/R), their metadata as a TSV, and optionally as a group file: of their
source files, or (``copy_to``) of local two-column copies written by the query, as seed §3.5.2.1 does.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.export import export_wide, write_spectrum_files
from sensorbot.spectra.groups import Group, save_groups
from sensorbot.spectra.readers.base import resolve_path


@EXPERIMENT.register("library_query")
@declared
class LibraryQuery(Experiment):
    """Load ``dataset`` (a library query), export it as ``export`` (tsv, csv or none), save ``group`` if named.

    ``copy_to``: a folder (repository-relative or absolute) for two-column copies of the matches; the
    group then lists the copies. ``run`` puts them in the run directory (``spectra/``).
    """

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
    }

    export: Annotated[Literal["tsv", "csv", "none"], Doc("table of the matches")] = "tsv"
    group: Annotated[str | None, Doc("also save the matches as a group file (groups.yaml) of this name")] = None
    copy_to: Annotated[str | None, Doc("folder for two-column copies of the matches (run: the run directory)")] = None

    def run(self, ctx: RunContext) -> dict[str, float]:
        data = ctx.build("dataset").load()
        table = data.metadata.copy()
        table.insert(0, "label", data.labels)
        ctx.log_text(table.to_csv(sep="\t", index=False), "matches.tsv")
        if self.export != "none":
            path = export_wide(data, ctx.artifact_path(f"spectra.{self.export}"))
            ctx.log_artifact(path)
        copies = None
        if self.copy_to:
            folder = (
                ctx.output_dir / "spectra" if self.copy_to == "run" else resolve_path(self.copy_to, "copy_to", False)
            )
            copies = [str(p) for p in write_spectrum_files(data.spectra(), folder)]
        if self.group:
            group = Group(self.group, copies) if copies is not None else Group.from_set(self.group, data)
            path = save_groups([group], ctx.artifact_path("groups.yaml"))
            ctx.log_artifact(path)
        return {
            "n_spectra": float(len(data)),
            "n_classes": float(len(data.classes)),
            "n_points": float(data.n_points),
            "range_min_cm1": float(data.wavenumbers[0]),
            "range_max_cm1": float(data.wavenumbers[-1]),
        }
