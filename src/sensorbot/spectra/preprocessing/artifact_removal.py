"""Artifact removal (seed §3.5.3): subtract the best-fitting non-negative multiple of a measured artifact.

Some optical paths add their own Raman signal to every spectrum (a sapphire ball lens, a fibre);
the user measures it alone (e.g. on aluminium, whose own response is negligible) and the step fits
``y ≈ s·a + V c`` — ``a`` the artifact spectrum, ``s ≥ 0`` its scale, ``V c`` an optional polynomial of
``poly_order`` (absorbing the fluorescence under both) — by least squares, and subtracts ``s·a`` only.

With a single non-negative unknown this constrained least-squares problem has a closed form, solved
for the whole batch at once: project ``a`` and every ``y`` off the polynomial space, ``s =
max(0, ⟨a', y'⟩ / ⟨a', a'⟩)`` (the objective is a convex quadratic in ``s`` once ``c`` is eliminated,
so clipping the unconstrained optimum at 0 is the NNLS solution; tested against ``scipy.optimize.nnls``).

The artifact comes from a two-column text file (wavenumber cm⁻¹, intensity; ``path`` absolute or
relative to the repository root) or inline lists. An
artifact on another axis than the spectra is refused, unless ``resample: true`` asks for explicit
linear interpolation onto the spectra's axis (it must cover that axis: no extrapolation).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np

from sensorbot.registry import INPUT_PATH, PREPROCESS
from sensorbot.registry.declare import Ge, declared
from sensorbot.spectra.preprocessing._polyfit import basis
from sensorbot.spectra.preprocessing.base import PreprocessStep, check_axis


def load_artifact(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(wavenumbers, intensities)`` from a two-column text file, sorted ascending."""
    table = np.loadtxt(path, ndmin=2)
    if table.shape[1] < 2:
        raise ValueError(f"artifact file {path}: expected two columns (wavenumber, intensity)")
    order = np.argsort(table[:, 0])
    return table[order, 0], table[order, 1]


def reference_on_axis(w: np.ndarray, a: np.ndarray, wavenumbers: np.ndarray, resample: bool, what: str) -> np.ndarray:
    """Reference spectrum (or rows of spectra) ``a`` on axis ``w``, put on the spectra's axis.

    The same axis (within 1e-6 cm⁻¹) passes as is; another one is refused unless ``resample`` asks for
    linear interpolation, which must not extrapolate.
    """
    if w.shape == wavenumbers.shape and np.allclose(w, wavenumbers, rtol=0, atol=1e-6):
        return a
    if not resample:
        raise ValueError(
            f"{what} is on another axis ({w.size} points, {w[0]:g}..{w[-1]:g} cm^-1) than "
            f"the spectra ({wavenumbers.size} points, {wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1); "
            "bin both to one axis or set resample: true to interpolate it linearly"
        )
    if wavenumbers[0] < w[0] - 1e-9 or wavenumbers[-1] > w[-1] + 1e-9:
        raise ValueError(
            f"{what} ({w[0]:g}..{w[-1]:g} cm^-1) does not cover the spectra's axis "
            f"({wavenumbers[0]:g}..{wavenumbers[-1]:g} cm^-1); refusing to extrapolate"
        )
    rows = np.atleast_2d(a)
    out = np.stack([np.interp(wavenumbers, w, r) for r in rows])  # a handful of references, not spectra
    return out if a.ndim == 2 else out[0]


@PREPROCESS.register("artifact_removal")
@declared
class ArtifactRemoval(PreprocessStep):
    """Subtract the best non-negative multiple of a measured artifact spectrum (see module docs).

    After ``transform``, ``scale_`` holds the fitted scale ``s`` of every spectrum.
    """

    per_spectrum = ("scale_",)

    path: INPUT_PATH | None = None
    artifact_wavenumbers: list[float] | None = None
    artifact_intensities: list[float] | None = None
    poly_order: Annotated[int, Ge(0)] | None = 2
    resample: bool = False

    def check_relations(self) -> None:
        if (self.path is None) == (self.artifact_wavenumbers is None):
            raise ValueError(
                "give the artifact either as 'path' (a two-column file) or as 'artifact_wavenumbers' + "
                "'artifact_intensities'"
            )
        if self.artifact_wavenumbers is not None and (
            self.artifact_intensities is None or len(self.artifact_intensities) != len(self.artifact_wavenumbers)
        ):
            raise ValueError("'artifact_wavenumbers' and 'artifact_intensities' must have the same length")

    def min_points(self) -> int:
        return (self.poly_order or 0) + 3

    def artifact_spectrum(self) -> tuple[np.ndarray, np.ndarray]:
        """The artifact as given: ``(wavenumbers, intensities)``, ascending."""
        if self.path is not None:
            from sensorbot.spectra.readers.base import resolve_path

            w, a = load_artifact(resolve_path(self.path))
        else:
            w = np.asarray(self.artifact_wavenumbers, dtype=np.float64)
            a = np.asarray(self.artifact_intensities, dtype=np.float64)
            order = np.argsort(w)
            w, a = w[order], a[order]
        check_axis(w, a.size, "artifact spectrum")
        if not np.all(np.isfinite(a)):
            raise ValueError("the artifact spectrum contains NaN or inf")
        return w, a

    def artifact_on(self, wavenumbers: np.ndarray) -> np.ndarray:
        """The artifact on the spectra's axis: the same axis, or explicitly resampled (``resample``)."""
        w, a = self.artifact_spectrum()
        return reference_on_axis(w, a, wavenumbers, self.resample, "the artifact spectrum")

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        a = self.artifact_on(wavenumbers)
        if self.poly_order is None:
            a_res, X_res = a, X
        else:
            B = basis(wavenumbers, self.poly_order)
            a_res = a - B.fit(a[None])[0]
            X_res = X - B.fit(X)
        energy = float(a_res @ a_res)
        if energy <= 1e-300:
            raise ValueError("the artifact spectrum is (within the polynomial) flat: nothing to fit; lower poly_order")
        scale = np.maximum(X_res @ a_res / energy, 0.0)
        self.scale_ = scale
        return X - scale[:, None] * a[None, :], wavenumbers
