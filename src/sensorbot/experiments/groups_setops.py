"""``groups_setops``: build groups, combine them with set operations, save a group file (seed §3.5.2).

Groups come from a group file (``group_file``) or from the dataset's labels (a ``files`` dataset gives
one group per subfolder, without reading the spectra). Each operation
``{op: union|intersection|difference, a: <group>, b: <group>, name: <new>, notes: ..., range: [lo, hi]}``
is previewed (count and file names, logged to ``previews.json``); with ``commit`` the results join the
groups, so later operations can use them, and all groups are written to ``groups.yaml`` (and ``save_to``).
"""

from __future__ import annotations

import logging
import re
from typing import Annotated, Any, ClassVar

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.groups import OPERATIONS, Group, groups_from_labels, load_groups, save_groups
from sensorbot.spectra.readers.base import resolve_path

log = logging.getLogger(__name__)


def _metric_name(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z_]+", "_", name).strip("_")


@EXPERIMENT.register("groups_setops")
@declared
class GroupsSetops(Experiment):
    """Apply ``operations`` to groups from ``group_file`` (or the dataset's labels); save the result."""

    nodes: ClassVar[dict[str, str]] = {
        "dataset": "dataset",
    }
    rerun_isolated = ("task.save_to",)

    operations: list[dict[str, Any]] | None = None
    group_file: Annotated[
        str | None, Doc("load the groups from this group file instead of the dataset's subfolders")
    ] = None
    commit: bool = True
    save_to: Annotated[str | None, Doc("also write the group file here (repository-relative or absolute)")] = None

    def check_relations(self) -> None:
        for i, op in enumerate(self.operations or []):
            missing = {"op", "a", "b"} - set(op)
            if missing or op.get("op") not in OPERATIONS:
                raise ValueError(f"operations[{i}]: needs op (one of {sorted(OPERATIONS)}), a, b; got {op!r}")
            unknown = set(op) - {"op", "a", "b", "name", "notes", "range"}
            if unknown:
                raise ValueError(f"operations[{i}]: unknown keys {sorted(unknown)}")

    def _groups(self, ctx: RunContext) -> list[Group]:
        if self.group_file:
            return load_groups(resolve_path(self.group_file, "group_file"))
        dataset = ctx.build("dataset")
        if hasattr(dataset, "files"):
            by_group: dict[str, list[str]] = {}
            for path, group in dataset.files():
                by_group.setdefault(group, []).append(str(path))
            return [Group(name, files) for name, files in by_group.items()]
        return groups_from_labels(dataset.load())

    def run(self, ctx: RunContext) -> dict[str, float]:
        groups = {g.name: g for g in self._groups(ctx)}
        previews = []
        metrics: dict[str, float] = {}
        for i, op in enumerate(self.operations or []):
            for key in ("a", "b"):
                if op[key] not in groups:
                    raise ConfigError(f"task.operations[{i}].{key}: no group {op[key]!r}; groups: {', '.join(groups)}")
            pending = OPERATIONS[op["op"]](
                groups[op["a"]], groups[op["b"]], op.get("name"), op.get("notes", ""), op.get("range")
            )
            preview = pending.preview()
            previews.append(preview)
            log.info(
                "%s %s, %s -> %s: %d files",
                preview["operation"],
                *preview["operands"],
                preview["name"],
                preview["count"],
            )
            metrics[f"{_metric_name(pending.name)}_n_files"] = float(pending.count)
            if self.commit:
                groups[pending.name] = pending.commit()
        ctx.log_json(previews, "previews.json")
        path = save_groups(groups.values(), ctx.artifact_path("groups.yaml"))
        ctx.log_artifact(path)
        if self.save_to and self.commit:
            save_groups(groups.values(), resolve_path(self.save_to, "save_to", must_exist=False))
        return {"n_groups": float(len(groups)), "n_operations": float(len(self.operations or [])), **metrics}
