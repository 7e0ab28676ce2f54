"""The base of the preprocessing steps that apply a calibration stored by the ``instrument_calibration``
experiment (``task.store``): one ``file`` parameter, read once, refused when the step is built if unusable."""

from __future__ import annotations

from functools import cached_property
from typing import Annotated, Any, ClassVar

from sensorbot.registry.declare import Doc, declared
from sensorbot.spectra.preprocessing.base import PreprocessStep
from sensorbot.spectra.readers.base import resolve_path


@declared
class StoredCalibrationStep(PreprocessStep):
    """A step whose ``calibration_`` is the stored calibration ``file`` holds (``stored.load`` reads it)."""

    stored: ClassVar[Any]
    file: Annotated[str, Doc("a calibration file written by instrument_calibration (task.store)")]

    def check_relations(self) -> None:
        self.calibration_  # noqa: B018 - loading the stored calibration is the check that it can be used

    @cached_property
    def calibration_(self) -> Any:
        """The stored calibration ``file`` holds (read once)."""
        return self.stored.load(resolve_path(self.file, "file"))
