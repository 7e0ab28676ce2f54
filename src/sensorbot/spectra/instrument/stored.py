"""Stored calibrations: the files the ``instrument_calibration`` experiment writes (``task.store``) and reads
back, and the base of the preprocessing steps that apply one (a ``file`` parameter, read once, refused when
the step is built if unusable).

A stored file is JSON that :func:`read_stored` validates against its dataclass with pydantic (strict types,
every key known and present, the dataclass's own invariants): a truncated, hand-edited or foreign file is an
error naming the file and the keys at fault, and nothing in it is executed. A run replaces each file whole
(:func:`sensorbot.paths.write_atomic`), so that a killed run never leaves half a calibration behind;
:func:`store_lock` lets one writer at a time replace a folder's files, and :func:`digest` is how an intensity
curve names the wavenumber calibration whose axis it was made on.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, ClassVar, TypeVar

from filelock import FileLock, Timeout
from pydantic import TypeAdapter, ValidationError

from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep
from sensorbot.spectra.readers.base import resolve_path

T = TypeVar("T")


class StoredCalibrationError(ValueError):
    """A stored calibration file that cannot be used (names the file, the keys and what was expected)."""


def digest(text: str | bytes) -> str:
    """The SHA-256 (hex) of a stored file's text, as written (UTF-8)."""
    return hashlib.sha256(text.encode() if isinstance(text, str) else text).hexdigest()


def read_stored(kind: type[T], path: Path | str) -> T:
    """The ``kind`` calibration that the JSON file ``path`` holds, validated (module docs)."""
    return read_stored_digest(kind, path)[0]


def read_stored_digest(kind: type[T], path: Path | str) -> tuple[T, str]:
    """:func:`read_stored`, with the :func:`digest` of the bytes it validated (one read of the file)."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise StoredCalibrationError(f"{path}: cannot read the stored calibration ({exc.strerror or exc})") from None
    try:
        return TypeAdapter(kind).validate_json(text, strict=True), digest(text)
    except ValidationError as exc:
        problems = [f"{'.'.join(map(str, e['loc'])) or 'the file'}: {_message(e)}" for e in exc.errors()]
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise StoredCalibrationError(
            f"{path}: not a {kind.__name__} as instrument_calibration writes it: {'; '.join(problems[:5])}{more}"
        ) from None


def _message(error: Any) -> str:
    """A pydantic error's message; the dataclass's own ValueError without pydantic's prefix."""
    return str(error["ctx"]["error"]) if error["type"] == "value_error" else error["msg"]


@contextmanager
def store_lock(folder: Path, timeout_s: float = 300.0) -> Iterator[None]:
    """Hold an exclusive lock on the stored calibrations of ``folder`` (a ``.store.lock`` file in it) while a
    run replaces files there, so that two runs never interleave their writes of one group. The operating
    system releases it if the holder dies; waiting longer than ``timeout_s`` is an error naming the folder."""
    lock = FileLock(folder / ".store.lock", timeout=timeout_s)
    try:
        lock.acquire()
    except Timeout:
        raise StoredCalibrationError(
            f"{folder}: another run has held the stored calibrations' lock ({lock.lock_file}) for over {timeout_s:g} s"
        ) from None
    try:
        yield
    finally:
        lock.release()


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
