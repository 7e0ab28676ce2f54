"""Reading spectra from files and folders: the ``auto`` reader and the ``files`` dataset (seed §3.5.2).

The ``auto`` reader picks the format by extension and content: ``.spc`` is SPC, a text file whose first
line is a B&W Tek signature is BWtek, a table with a header naming three or more columns is a wide
table, anything else two-column text. The ``files`` dataset reads single files, folders filtered by a
glob pattern, or several folders, and makes **groups from subfolder names**.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated, Any, Literal

from sensorbot.registry import DATASET, INPUT_PATH, READER, build
from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.model import SpectralSet, Spectrum
from sensorbot.spectra.readers.base import resolve_path, spectra_to_set
from sensorbot.spectra.readers.bwtek import BWTekReader, is_bwtek
from sensorbot.spectra.readers.spc import SpcReader
from sensorbot.spectra.readers.text import TextReader, guess_layout, is_numeric_row, read_lines, split_fields
from sensorbot.spectra.readers.wide_table import WideTableReader

log = logging.getLogger(__name__)

RESAMPLE_KEYS = {"start", "stop", "step", "mode", "coverage"}


def check_resample(resample: dict[str, Any] | None) -> None:
    """Validate a ``resample`` node (the keyword arguments of ``binning.resample``)."""
    if resample is None:
        return
    unknown = set(resample) - RESAMPLE_KEYS
    missing = {"start", "stop", "step"} - set(resample)
    if unknown or missing:
        raise ValueError(
            f"parameter 'resample': needs start, stop, step (cm^-1) and optionally mode, coverage; "
            f"unknown {sorted(unknown)}, missing {sorted(missing)}"
        )


def sniff_reader(path: Path) -> Any:
    """The reader for one file, by extension and first lines."""
    if path.suffix.lower() == ".spc":
        return SpcReader()
    lines = read_lines(path)[:400]
    if lines and is_bwtek(lines[0]):
        return BWTekReader()
    data = next((i for i, line in enumerate(lines) if line.strip() and _numeric(line)), None)
    if data is not None and data > 0:
        sep, _ = guess_layout(lines[data])
        names = split_fields(lines[data - 1], sep)
        fields = split_fields(lines[data], sep)
        if len(fields) >= 3 and len([n for n in names if n]) >= 3:
            return WideTableReader(sep=sep)
    return TextReader()


def _numeric(line: str) -> bool:
    return is_numeric_row(split_fields(line, guess_layout(line)[0]), 2)


@READER.register("auto")
class AutoReader:
    """Choose the reader per file: SPC by extension; BWtek, wide table or two-column text by content."""

    def read(self, path: Path | str) -> list[Spectrum]:
        path = Path(path)
        return sniff_reader(path).read(path)


def find_files(root: Path, pattern: str, recursive: bool) -> list[Path]:
    """Files under ``root`` matching ``pattern`` (sorted; hidden files skipped)."""
    if root.is_file():
        return [root]
    found = root.rglob(pattern) if recursive else root.glob(pattern)
    return sorted(p for p in found if p.is_file() and not p.name.startswith("."))


@DATASET.register("files")
@declared
class FilesDataset:
    """Spectra from files and folders.

    ``paths``: files or folders (absolute or relative to the repository root). ``pattern``: glob
    filter inside folders (``recursive`` searches subfolders). ``reader``: a registered reader name
    (default ``auto``) or a node ``{name: ..., <params>}``. ``groups``: ``subfolder`` labels every
    spectrum with its subfolder path below the given folder (files directly in it get the folder's
    name), ``none`` leaves labels empty. ``resample``: ``{start, stop, step, mode, coverage}`` (cm⁻¹)
    to put spectra on a common axis; without it all files must share one axis.
    """

    paths: list[INPUT_PATH]
    pattern: str = "*"
    reader: Annotated[
        str | dict[str, Any],
        Doc("auto, text, bwtek, horiba, wide_table, spc, or {name: text, sep: ';', header_lines: 2}"),
    ] = "auto"
    recursive: bool = True
    groups: Literal["subfolder", "none"] = "subfolder"
    resample: Annotated[
        dict[str, Any] | None, Doc("{start, stop, step, mode, coverage} in cm^-1 when files have different axes")
    ] = None

    def check_relations(self) -> None:
        if not self.paths:
            raise ValueError("parameter 'paths': give at least one file or folder")
        check_resample(self.resample)
        for i, p in enumerate(self.paths):
            resolve_path(p, parameter=f"paths[{i}]")

    def files(self) -> list[tuple[Path, str]]:
        """``(file, group)`` for every matching file, in order of ``paths``."""
        out = []
        for i, p in enumerate(self.paths):
            root = resolve_path(p, parameter=f"paths[{i}]")
            matches = find_files(root, self.pattern, self.recursive)
            if not matches:
                log.warning("%s: no file matches %r", root, self.pattern)
            for f in matches:
                rel = f.parent.relative_to(root) if root.is_dir() else Path(".")
                home = root if root.is_dir() else root.parent
                group = home.name if rel == Path(".") else rel.as_posix()
                out.append((f, group if self.groups == "subfolder" else ""))
        return out

    def load_spectra(self) -> list[Spectrum]:
        reader = build(READER, self.reader, where="dataset.reader")
        spectra = []
        for f, group in self.files():
            for s in reader.read(f):
                s.metadata.setdefault("group", group)
                s.metadata["label"] = s.metadata.get("group", group)
                spectra.append(s)
        return spectra

    def load(self) -> SpectralSet:
        return spectra_to_set(self.load_spectra(), self.resample, what="files dataset")
