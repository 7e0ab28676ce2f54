"""Groups of spectra, set operations on them, and group files (seed §3.5.2: data management).

A :class:`Group` is a named, ordered set of spectrum files (their absolute paths are the identities)
with notes and an optional wavenumber range (cm⁻¹). :func:`union`, :func:`intersection` and
:func:`difference` build a :class:`SetOperation` whose :meth:`~SetOperation.preview` shows the count
and file names before :meth:`~SetOperation.commit` makes the new group; the semantics are Python's set
semantics on the file identities, with the order of the first operand (then the second) kept.

A group file (YAML) stores every group's files (relative to the group file's folder where possible),
range and notes, and :func:`load_groups` restores them exactly; a group file naming a missing file is
an error naming the group file, the group and the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sensorbot.paths import write_atomic
from sensorbot.registry import READER, build
from sensorbot.spectra.model import SpectralSet, Spectrum

FORMAT_KEY = "sensorbot_group_file"
FORMAT_VERSION = 1


class GroupFileError(ValueError):
    """A group file that cannot be restored; the message names the file and the group."""


def identity(path: str | Path) -> str:
    """The identity of a spectrum file: its absolute, normalised path (symbolic links are not followed)."""
    return os.path.abspath(os.path.expanduser(str(path)))


def _check_range(value: Any, where: str) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: range must be [low, high] in cm^-1, got {value!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        raise ValueError(f"{where}: range must be finite with low < high, got {value!r}")
    return (lo, hi)


@dataclass
class Group:
    """A named group of spectrum files with notes and an optional wavenumber range (cm⁻¹)."""

    name: str
    files: list[str] = field(default_factory=list)
    notes: str = ""
    range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not str(self.name).strip():
            raise ValueError("a group needs a non-empty name")
        self.name = str(self.name)
        self.files = list(dict.fromkeys(identity(f) for f in self.files))
        self.range = _check_range(self.range, f"group {self.name!r}")

    def __len__(self) -> int:
        return len(self.files)

    @property
    def identities(self) -> set[str]:
        return set(self.files)

    @classmethod
    def from_set(cls, name: str, data: SpectralSet, notes: str = "", range: Sequence[float] | None = None) -> Group:
        """The group of the source files of a set's spectra (metadata column ``source``)."""
        if "source" not in data.metadata.columns:
            raise ValueError("spectral set has no 'source' metadata: its spectra do not come from files")
        return cls(name, data.metadata["source"].astype(str).tolist(), notes, range)

    def load(self, reader: str | dict[str, Any] = "auto", resample: dict[str, Any] | None = None) -> SpectralSet:
        """Read the group's files; labels are the group name.

        With a ``range`` and ``resample`` without start/stop, the range gives them; with a range and no
        ``resample``, each spectrum is cut to the range (then all must share one axis).
        """
        from sensorbot.spectra.readers.base import spectra_to_set

        spectra = self.read(reader)
        if self.range is not None:
            if resample is not None:
                resample = {"start": self.range[0], "stop": self.range[1], **resample}
            else:
                spectra = [_crop(s, self.range) for s in spectra]
        return spectra_to_set(spectra, resample, what=f"group {self.name!r}")

    def read(self, reader: str | dict[str, Any] = "auto") -> list[Spectrum]:
        """The group's spectra as read (own axes), labelled with the group name."""
        missing = [f for f in self.files if not Path(f).is_file()]
        if missing:
            raise GroupFileError(f"group {self.name!r}: {len(missing)} missing file(s), e.g. {missing[0]}")
        instance = build(READER, reader, where=f"group {self.name}.reader")
        spectra = []
        for f in self.files:
            for s in instance.read(f):
                s.metadata["group"] = self.name
                s.metadata["label"] = self.name
                spectra.append(s)
        return spectra


def _crop(s: Spectrum, bounds: tuple[float, float]) -> Spectrum:
    keep = (s.wavenumbers >= bounds[0]) & (s.wavenumbers <= bounds[1])
    return Spectrum(s.wavenumbers[keep], s.intensities[keep], s.metadata)


@dataclass
class SetOperation:
    """A set operation not yet committed: inspect :meth:`preview`, then :meth:`commit`."""

    operation: str
    operands: tuple[Group, Group]
    name: str
    notes: str = ""
    range: tuple[float, float] | None = None

    @property
    def files(self) -> list[str]:
        a, b = self.operands
        if self.operation == "union":
            return list(dict.fromkeys([*a.files, *b.files]))
        if self.operation == "intersection":
            return [f for f in a.files if f in b.identities]
        return [f for f in a.files if f not in b.identities]

    @property
    def count(self) -> int:
        return len(self.files)

    def preview(self) -> dict[str, Any]:
        """What :meth:`commit` would make: operation, operands, count and file names."""
        a, b = self.operands
        return {
            "operation": self.operation,
            "operands": [a.name, b.name],
            "name": self.name,
            "count": self.count,
            "names": [Path(f).name for f in self.files],
        }

    def commit(self) -> Group:
        return Group(self.name, self.files, self.notes, self.range if self.range else self.operands[0].range)


def _operation(op: str, a: Group, b: Group, name: str | None, notes: str, range: Any) -> SetOperation:
    symbol = {"union": "|", "intersection": "&", "difference": "-"}[op]
    return SetOperation(op, (a, b), name or f"{a.name} {symbol} {b.name}", notes, _check_range(range, op))


def union(a: Group, b: Group, name: str | None = None, notes: str = "", range: Any = None) -> SetOperation:
    """Files in ``a`` or ``b`` (``a``'s order, then ``b``'s new ones); range from ``a`` unless given."""
    return _operation("union", a, b, name, notes, range)


def intersection(a: Group, b: Group, name: str | None = None, notes: str = "", range: Any = None) -> SetOperation:
    """Files in both ``a`` and ``b`` (``a``'s order)."""
    return _operation("intersection", a, b, name, notes, range)


def difference(a: Group, b: Group, name: str | None = None, notes: str = "", range: Any = None) -> SetOperation:
    """Files in ``a`` but not in ``b`` (``a``'s order)."""
    return _operation("difference", a, b, name, notes, range)


OPERATIONS = {"union": union, "intersection": intersection, "difference": difference}


def groups_from_labels(data: SpectralSet, notes: str = "") -> list[Group]:
    """One group per label of a set (e.g. the subfolder groups of a ``files`` dataset)."""
    if "source" not in data.metadata.columns:
        raise ValueError("spectral set has no 'source' metadata: its spectra do not come from files")
    sources = data.metadata["source"].astype(str).to_numpy()
    return [Group(label, sources[data.labels == label].tolist(), notes) for label in dict.fromkeys(data.labels)]


def _relative(path: str, folder: Path) -> str:
    try:
        return os.path.relpath(path, folder)
    except ValueError:  # another drive (Windows): keep it absolute
        return path


def save_groups(groups: Iterable[Group], path: str | Path) -> Path:
    """Write a group file: each group's name, notes, range (cm⁻¹) and files relative to the file's folder.

    The file is replaced whole (:func:`sensorbot.paths.write_atomic`): ``save_to`` is often the group file the
    run read, and a killed run must leave it as it was."""
    path = Path(path)
    groups = list(groups)
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise ValueError(f"group names must be unique, got {names}")
    folder = Path(identity(path)).parent
    doc = {
        FORMAT_KEY: FORMAT_VERSION,
        "groups": [
            {
                "name": g.name,
                "notes": g.notes,
                "range_cm1": list(g.range) if g.range else None,
                "files": [_relative(f, folder) for f in g.files],
            }
            for g in groups
        ],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


def load_groups(path: str | Path, check_files: bool = True) -> list[Group]:
    """Restore the groups of a group file; missing files (with ``check_files``) are an error."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise GroupFileError(f"group file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise GroupFileError(f"group file {path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or doc.get(FORMAT_KEY) != FORMAT_VERSION or not isinstance(doc.get("groups"), list):
        raise GroupFileError(f"group file {path}: expected '{FORMAT_KEY}: {FORMAT_VERSION}' and a 'groups' list")
    folder = Path(identity(path)).parent
    groups = []
    for i, node in enumerate(doc["groups"]):
        where = f"group file {path}, groups[{i}]"
        if not isinstance(node, dict) or "name" not in node:
            raise GroupFileError(f"{where}: each group needs a 'name'")
        files = [f if os.path.isabs(f) else str(folder / f) for f in node.get("files") or []]
        try:
            group = Group(node["name"], files, node.get("notes") or "", node.get("range_cm1"))
        except ValueError as exc:
            raise GroupFileError(f"{where}: {exc}") from None
        if check_files:
            missing = [f for f in group.files if not Path(f).is_file()]
            if missing:
                raise GroupFileError(
                    f"{where} ({group.name!r}): {len(missing)} file(s) do not exist: "
                    + ", ".join(missing[:5])
                    + (" ..." if len(missing) > 5 else "")
                )
        groups.append(group)
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise GroupFileError(f"group file {path}: group names repeat: {names}")
    return groups
