"""The ``group_file`` dataset: the spectra of the groups a group file (:mod:`sensorbot.spectra.groups`) lists."""

from __future__ import annotations

from typing import Annotated, Any

from sensorbot.registry import DATASET
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.groups import GroupFileError, load_groups
from sensorbot.spectra.model import SpectralSet


@DATASET.register("group_file")
@declared
class GroupFileDataset:
    """Spectra of the groups in a group file (labels = group names).

    ``groups`` selects group names (default all); ``reader`` reads the files (default ``auto``);
    ``resample`` ``{start, stop, step, mode, coverage}`` (cm⁻¹; a group's range gives start/stop).
    """

    path: str
    groups: Annotated[list[str] | None, Doc("names of the groups to load; null: all")] = None
    reader: str | dict[str, Any] = "auto"
    resample: Annotated[
        dict[str, Any] | None, Doc("{step, mode, coverage} (+ start, stop unless the groups share one range), cm^-1")
    ] = None

    def check_relations(self) -> None:
        from sensorbot.spectra.readers.files import check_resample

        # The file is usually written by an earlier run (groups_setops), so it is looked for in load().
        if not str(self.path).strip():
            raise ValueError("parameter 'path': give the group file")
        check_resample({"start": 0, "stop": 1, **self.resample} if self.resample else None)

    def load(self) -> SpectralSet:
        from sensorbot.spectra.readers.base import resolve_path, spectra_to_set

        file = resolve_path(self.path, must_exist=False)
        if not file.is_file():
            raise GroupFileError(
                f"dataset.path: group file {self.path!r} does not exist (looked at {file}); write one with "
                f"'sensorbot experiment=groups_setops task.save_to={self.path}'"
            )
        groups = load_groups(file)
        if self.groups is not None:
            unknown = sorted(set(self.groups) - {g.name for g in groups})
            if unknown:
                raise GroupFileError(f"group file {file}: no group(s) {unknown}; has {[g.name for g in groups]}")
            groups = [g for g in groups if g.name in self.groups]
        if self.resample is None:
            return SpectralSet.concat([g.load(self.reader) for g in groups])
        spectra = [s for g in groups for s in g.read(self.reader)]
        bounds = {g.range for g in groups}
        resample = dict(self.resample)
        if len(bounds) == 1 and None not in bounds:
            lo, hi = bounds.pop()
            resample = {"start": lo, "stop": hi, **resample}
        return spectra_to_set(spectra, resample, what=f"group file {file}")
