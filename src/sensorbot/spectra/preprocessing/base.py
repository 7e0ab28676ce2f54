"""The preprocessing step interface (seed §3.5.3): sklearn-style fit/transform on a 2-D batch and its axis.

Every step is a registered ``preprocess`` component, a subclass of :class:`PreprocessStep`:

- ``step.fit(X, wavenumbers) -> step`` learns whatever the step needs from a training batch (most
  steps are stateless and only record the axis they saw);
- ``step.transform(X, wavenumbers) -> (X_new, wavenumbers_new)`` processes a batch. ``X`` is
  ``(n_spectra, n_points)`` float64, ``wavenumbers`` ``(n_points,)`` cm⁻¹ strictly ascending. Steps
  that change the axis (crop, bin) return the new axis; the others return the axis unchanged;
- ``step.fit_transform(X, wavenumbers)`` does both.

Failures are per spectrum and never silent: a spectrum that contains NaN/inf on input, or that a step
cannot process (a constant spectrum has no fluorescence-to-signal ratio, a zero-norm spectrum cannot be
normalised), comes out as a row of NaN and its index and reason are in ``step.failures_``
(``{row index: reason}``, for the last ``transform``). :class:`~sensorbot.spectra.preprocessing.pipeline.Pipeline`
collects them across steps. Batch-level mistakes (wrong shapes, an unsorted axis, a spectrum shorter
than a filter window) raise ``ValueError`` at once.

Steps are plain picklable objects (numpy arrays and Python scalars only), so a fitted pipeline can be
logged inside an MLflow model.
"""

from __future__ import annotations

from typing import Annotated, ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from sensorbot.registry.declare import Doc, Unit, declared


def check_axis(wavenumbers: np.ndarray, n_points: int, what: str) -> np.ndarray:
    """The axis as float64, refusing NaN/inf, a length mismatch or a non-ascending order."""
    axis = np.asarray(wavenumbers, dtype=np.float64)
    if axis.ndim != 1:
        raise ValueError(f"{what}: wavenumbers must be 1-D, got shape {axis.shape}")
    if axis.size != n_points:
        raise ValueError(f"{what}: {axis.size} wavenumbers for spectra of {n_points} points")
    if not np.all(np.isfinite(axis)):
        raise ValueError(f"{what}: the wavenumber axis contains NaN or inf")
    if axis.size > 1 and np.any(np.diff(axis) <= 0):
        raise ValueError(
            f"{what}: wavenumbers must be strictly ascending (cm^-1); sort the spectra and merge duplicate "
            "points first (e.g. with SpectralSet or the bin step)"
        )
    return axis


def check_batch(X: np.ndarray, wavenumbers: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``X`` as a C-contiguous float64 ``(n, p)`` array and its checked axis."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        raise ValueError(f"{what}: expected a 2-D batch (n_spectra, n_points); use X[None, :] for one spectrum")
    if X.ndim != 2:
        raise ValueError(f"{what}: expected a 2-D batch (n_spectra, n_points), got shape {X.shape}")
    return np.ascontiguousarray(X), check_axis(wavenumbers, X.shape[1], what)


def flat_rows(X: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Rows whose range is zero or at rounding level (``ptp ≤ rtol · max|y|``): constant spectra.

    Earlier steps leave rounding noise on a constant spectrum (a wavelet round trip does), which a
    plain ``ptp == 0`` would take for signal and blow up to a full 0..1 spectrum.
    """
    if X.shape[1] == 0:
        return np.ones(X.shape[0], dtype=bool)
    return np.ptp(X, axis=1) <= rtol * np.abs(X).max(axis=1)


class PreprocessStep(BaseEstimator):
    """Base class of preprocessing steps.

    Subclasses implement :meth:`_transform` on the finite rows only and may override :meth:`_fit`.
    ``_transform(X, wavenumbers, failures)`` returns ``(X_new, wavenumbers_new)``; for a row it cannot
    process it sets ``failures[row] = reason`` (row index within the ``X`` it received) and the base
    class writes NaN into that output row. ``min_points`` is the shortest spectrum the step accepts.
    """

    #: The step accepts NaN/inf in its input (otherwise such rows fail before the step runs).
    accepts_nonfinite: ClassVar[bool] = False
    #: Attributes that ``_transform`` sets with one entry per row it received (e.g. a fitted
    #: background); the base class expands them to the whole batch (NaN, or 0 for integers, for
    #: rows that did not reach the step).
    per_spectrum: ClassVar[tuple[str, ...]] = ()

    @property
    def step_name(self) -> str:
        return getattr(self, "registered_name", type(self).__name__)

    def min_points(self) -> int:
        """Shortest spectrum (points) this step can process with its parameters."""
        return 1

    def fit(self, X: np.ndarray, wavenumbers: np.ndarray) -> PreprocessStep:
        """Learn from a training batch (``(n, p)``, axis in cm⁻¹); returns ``self``."""
        X, axis = check_batch(X, wavenumbers, self.step_name)
        self._check_length(axis.size)
        good = self._finite_rows(X)
        self._fit(X[good], axis)
        self.n_features_in_ = axis.size
        self.wavenumbers_in_ = axis
        return self

    def transform(self, X: np.ndarray, wavenumbers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Process a batch; returns ``(X_new, wavenumbers_new)``; failed rows are NaN (see ``failures_``)."""
        X, axis = check_batch(X, wavenumbers, self.step_name)
        self._check_length(axis.size)
        self._check_fitted_axis(axis)
        failures: dict[int, str] = {}
        good = np.ones(X.shape[0], dtype=bool)
        if not self.accepts_nonfinite:
            good = self._finite_rows(X)
            for i in np.flatnonzero(~good):
                bad = int(np.count_nonzero(~np.isfinite(X[i])))
                failures[int(i)] = f"{bad} of {X.shape[1]} intensities are NaN or inf"
        index = np.flatnonzero(good)
        local: dict[int, str] = {}
        if index.size:
            out, new_axis = self._transform(X[index] if index.size < X.shape[0] else X, axis, local)
        else:
            out, new_axis = self._transform(np.empty((0, X.shape[1])), axis, local)
        result = np.full((X.shape[0], out.shape[1]), np.nan)
        result[index] = out
        for i, reason in local.items():
            result[index[i]] = np.nan
            failures[int(index[i])] = reason
        for name in self.per_spectrum:
            self._expand(name, index, X.shape[0])
        self.failures_ = dict(sorted(failures.items()))
        return result, new_axis

    def _expand(self, name: str, index: np.ndarray, n_rows: int) -> None:
        values = np.asarray(getattr(self, name))
        if values.shape[:1] == (n_rows,) and index.size == n_rows:
            return
        if values.dtype == bool:
            fill: object = False
        elif values.dtype.kind == "U":
            fill = ""
        else:
            fill = 0 if np.issubdtype(values.dtype, np.integer) else np.nan
        full = np.full((n_rows, *values.shape[1:]), fill, dtype=values.dtype)
        full[index] = values
        setattr(self, name, full)

    def fit_transform(self, X: np.ndarray, wavenumbers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.fit(X, wavenumbers).transform(X, wavenumbers)

    def _fit(self, X: np.ndarray, wavenumbers: np.ndarray) -> None:
        """Learn parameters from the finite training rows; stateless steps keep this no-op."""

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _finite_rows(self, X: np.ndarray) -> np.ndarray:
        if self.accepts_nonfinite:
            return np.ones(X.shape[0], dtype=bool)
        return np.isfinite(X).all(axis=1)

    def _check_length(self, n_points: int) -> None:
        need = self.min_points()
        if n_points < need:
            raise ValueError(
                f"{self.step_name}: spectra have {n_points} points, but the step needs at least {need} "
                f"with its parameters ({self._describe_params()})"
            )

    def _check_fitted_axis(self, axis: np.ndarray) -> None:
        """Steps whose fitted state depends on the axis refuse a different one (override to enable)."""

    def _describe_params(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())


class BackgroundStep(PreprocessStep):
    """A background-subtraction step: subtracts the fitted background, clipping negative values to 0
    where ``clip_negative``."""

    clip_negative: bool

    def _subtract(self, X: np.ndarray, background: np.ndarray) -> np.ndarray:
        out = X - background
        if self.clip_negative:
            np.maximum(out, 0.0, out=out)
        return out


@declared
class WavenumberRange:
    """The ``start``/``stop`` pair of a step that works on a band of the axis, declared once for all of them."""

    start: Annotated[float, Unit("cm⁻¹"), Doc("lower end of the band")]
    stop: Annotated[float, Unit("cm⁻¹"), Doc("upper end, > start")]

    def check_relations(self) -> None:
        if not self.stop > self.start:
            raise ValueError(f"stop ({self.stop} cm^-1) must be greater than start ({self.start} cm^-1)")
