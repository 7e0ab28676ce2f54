"""``library_query``: query the spectral library by metadata and export the result (seed §3.5.2.1).

The query is the ``library_query`` dataset (``dataset.where``: ``{key: value | [values] | {op: value}}``);
any other dataset works too. The matches are written as a wide table with a metadata header block
(tab or CSV, for SPSS/Excel/R), their metadata as a TSV, and optionally as a group file.
"""

from __future__ import annotations

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT
from sensorbot.spectra.export import export_wide
from sensorbot.spectra.groups import Group, save_groups


@EXPERIMENT.register("library_query")
class LibraryQuery(Experiment):
    """Load ``dataset`` (a library query), export it as ``export`` (tsv, csv or none), save ``group`` if named."""

    def __init__(self, export: str = "tsv", group: str | None = None) -> None:
        if export not in ("tsv", "csv", "none"):
            raise ValueError(f"export must be 'tsv', 'csv' or 'none', got {export!r}")
        self.export = export
        self.group = group

    def run(self, ctx: RunContext) -> dict[str, float]:
        data = ctx.build("dataset").load()
        table = data.metadata.copy()
        table.insert(0, "label", data.labels)
        ctx.log_text(table.to_csv(sep="\t", index=False), "matches.tsv")
        if self.export != "none":
            path = export_wide(data, ctx.artifact_path(f"spectra.{self.export}"))
            ctx.log_artifact(path)
        if self.group:
            path = save_groups([Group.from_set(self.group, data)], ctx.artifact_path("groups.yaml"))
            ctx.log_artifact(path)
        return {
            "n_spectra": float(len(data)),
            "n_classes": float(len(data.classes)),
            "n_points": float(data.n_points),
            "range_min_cm1": float(data.wavenumbers[0]),
            "range_max_cm1": float(data.wavenumbers[-1]),
        }
