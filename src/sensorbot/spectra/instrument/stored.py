"""Stored calibrations: the files the ``instrument_calibration`` experiment writes (``task.store``) and reads
back, and the base of the preprocessing steps that apply one (a ``file`` parameter, read once, refused when
the step is built if unusable).

A stored file is JSON that :func:`read_stored` validates against its dataclass with pydantic (strict types,
every key known and present, the dataclass's own invariants): a truncated, hand-edited or foreign file is an
error naming the file and the keys at fault, and nothing in it is executed. :func:`write_stored` replaces a
file whole (a temporary file beside it, then a rename), so that a killed run or a concurrent one never leaves
half a calibration behind.
"""

from __future__ import annotations

import os
import tempfile
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, ClassVar, TypeVar

from pydantic import TypeAdapter, ValidationError

from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep
from sensorbot.spectra.readers.base import resolve_path

T = TypeVar("T")


class StoredCalibrationError(ValueError):
    """A stored calibration file that cannot be used (names the file, the keys and what was expected)."""


def read_stored(kind: type[T], path: Path | str) -> T:
    """The ``kind`` calibration that the JSON file ``path`` holds, validated (module docs)."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise StoredCalibrationError(f"{path}: cannot read the stored calibration ({exc.strerror or exc})") from None
    try:
        return TypeAdapter(kind).validate_json(text, strict=True)
    except ValidationError as exc:
        problems = [f"{'.'.join(map(str, e['loc'])) or 'the file'}: {_message(e)}" for e in exc.errors()]
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise StoredCalibrationError(
            f"{path}: not a {kind.__name__} as instrument_calibration writes it: {'; '.join(problems[:5])}{more}"
        ) from None


def _message(error: Any) -> str:
    """A pydantic error's message; the dataclass's own ValueError without pydantic's prefix."""
    return str(error["ctx"]["error"]) if error["type"] == "value_error" else error["msg"]


def write_stored(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (module docs)."""
    handle, staged = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(staged, path)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise


@declared
class StoredCalibrationStep(PreprocessStep):
    """A step whose ``calibration_`` is the stored calibration (of type ``stored``) that ``file`` holds."""

    stored: ClassVar[type]
    file: Annotated[str, Doc("a calibration file written by instrument_calibration (task.store)")]

    def check_relations(self) -> None:
        self.calibration_  # noqa: B018 - loading the stored calibration is the check that it can be used

    @cached_property
    def calibration_(self) -> Any:
        """The stored calibration ``file`` holds (read once)."""
        return read_stored(self.stored, resolve_path(self.file, "file"))
