"""Morphological background estimation: the seed's 2-D closing (§3.5.3.1) and the rolling-circle filter.

``morphological_2d`` does what the seed describes: the plot of the spectrum is rasterised into a 2-D
grid (one column per point; ``levels`` rows spanning the spectrum's own min..max, as an auto-scaled
plot would), the region *above* the curve is one binary image, and a binary **closing** with a
circular (disk) structuring element of ``radius`` pixels fills the narrow notches that the peaks cut
into that region. The lower edge of the closed region is the background. The circle size may follow
the fluorescence-to-signal ratio (``radius_from_fs``: the FS ratio of adaptive minmax picks one of
``fs_radii``, a smaller circle for stronger, more curved backgrounds).

``rolling_circle`` (Brandt et al. 2006, seed ref. [74]) rolls a circle of ``radius`` cm⁻¹ under the
spectrum, the intensity axis scaled by ``aspect`` (a.u. per cm⁻¹; automatic: the plot's aspect
``(max − min) / (axis span)``, so the circle is round on a square plot). The background is the upper
envelope of all circle positions that stay below the curve: a grey-scale **opening** with the
non-flat structuring function ``b(u) = sqrt(R² − u²)``.

How the two relate: closing the region above the curve is the complement of opening the region
below it (the umbra), and opening an umbra with a disk is the umbra of the grey-scale opening with the
disk's upper half, ``b`` above. So ``morphological_2d`` is the rolling-circle filter on a raster: with
the same circle in plot units (radius ``r`` pixels, ``levels`` rows over the intensity range) the two
agree up to one intensity level of quantisation (tested). The raster version costs ``levels`` times
more but is what the seed's software did, and its structuring element can be any binary shape.
"""

from __future__ import annotations

from dataclasses import field
from typing import Annotated

import numpy as np
from scipy import ndimage

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared
from sensorbot.spectra.preprocessing.adaptive_minmax import FS_THRESHOLDS, adaptive_minmax, fs_order
from sensorbot.spectra.preprocessing.base import PreprocessStep, flat_rows


def circle_profile(radius: float, spacing: float) -> np.ndarray:
    """Heights ``sqrt(R² − u²)`` of the upper half circle at offsets ``u = k·spacing``, ``|u| ≤ R``."""
    half = int(np.floor(radius / spacing))
    u = np.arange(-half, half + 1) * spacing
    return np.sqrt(np.maximum(radius**2 - u**2, 0.0))


def rolling_circle_background(X: np.ndarray, radius_points: float, heights_scale: np.ndarray) -> np.ndarray:
    """Grey opening of every row with the circle ``b(u) = sqrt(R² − u²)`` (R in points).

    ``heights_scale`` ``(n,)``: intensity units per point of offset, i.e. the circle in intensity is
    ``b(u) · heights_scale``; rows are divided by it, opened with one common structure, multiplied back.
    """
    profile = circle_profile(radius_points, 1.0)
    scaled = X / heights_scale[:, None]
    # Non-flat structuring functions are defined up to a constant; use b − R so the centre is 0.
    structure = (profile - profile.max())[None, :]
    pad = profile.size  # extend the curve by its edge values, then open (as morphological_2d does)
    extended = np.pad(scaled, ((0, 0), (pad, pad)), mode="edge")
    opened = ndimage.grey_opening(extended, structure=structure, mode="nearest")
    return opened[:, pad : pad + X.shape[1]] * heights_scale[:, None]


@PREPROCESS.register("rolling_circle")
@declared
class RollingCircle(PreprocessStep):
    """Rolling-circle background (circle of ``radius`` cm⁻¹ under the curve); see module docs."""

    per_spectrum = ("background_",)

    radius: Annotated[float, Gt(0), Unit("cm⁻¹")] = 100.0
    aspect: Annotated[float, Gt(0), Unit("a.u. per cm⁻¹"), Doc("null: automatic")] | None = None
    clip_negative: bool = True

    def min_points(self) -> int:
        return 3

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        spacing = float(np.mean(np.diff(wavenumbers)))  # cm^-1 per point (bin first for uneven axes)
        span = float(wavenumbers[-1] - wavenumbers[0])
        if self.aspect is None:
            flat = flat_rows(X)
            for i in np.flatnonzero(flat):
                failures[int(i)] = "constant spectrum: the automatic aspect (intensity range) is 0"
            aspect = np.where(flat, 1.0, np.ptp(X, axis=1) / span)
        else:
            aspect = np.full(X.shape[0], self.aspect)
        # A circle of R cm^-1 is R/spacing points wide; its height in a.u. per point is aspect·spacing.
        bg = rolling_circle_background(X, self.radius / spacing, aspect * spacing)
        self.background_ = bg
        out = X - bg
        return (np.maximum(out, 0.0) if self.clip_negative else out), wavenumbers


@PREPROCESS.register("morphological_2d")
@declared
class Morphological2D(PreprocessStep):
    """The seed's 2-D morphological background: binary closing of the rasterised plot (module docs)."""

    per_spectrum = ("background_", "radius_")

    radius: Annotated[int, Ge(1), Unit("pixels")] = 40
    levels: Annotated[int, Ge(8), Doc("intensity levels of the 2-D image")] = 400
    radius_from_fs: bool = False
    fs_radii: list[Annotated[int, Ge(1)]] = field(default_factory=lambda: [120, 90, 60, 40, 30, 20])
    clip_negative: bool = True

    def check_relations(self) -> None:
        if len(self.fs_radii) != len(FS_THRESHOLDS) + 1:
            raise ValueError(
                f"fs_radii needs {len(FS_THRESHOLDS) + 1} radii >= 1 (one per FS interval "
                f"{FS_THRESHOLDS}), got {self.fs_radii}"
            )

    def min_points(self) -> int:
        return 3

    def _radii(self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]) -> np.ndarray:
        if not self.radius_from_fs:
            return np.full(X.shape[0], self.radius)
        result = adaptive_minmax(X, wavenumbers, n_jobs=-1)
        failures.update(result.failures)
        fs = np.where(np.isfinite(result.fs_ratio), result.fs_ratio, 0.0)
        return fs_order(fs, FS_THRESHOLDS, tuple(self.fs_radii))

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        n, p = X.shape
        lo = X.min(axis=1, keepdims=True)
        flat = flat_rows(X)
        for i in np.flatnonzero(flat):
            failures[int(i)] = "constant spectrum: nothing to rasterise"
        span = np.where(flat[:, None], 1.0, np.ptp(X, axis=1, keepdims=True))
        # Pixel row of each point's intensity: level j covers intensities lo + (j, j+1]·span/levels.
        height = np.clip(np.ceil((X - lo) / span * self.levels), 0, self.levels).astype(np.int64)
        radii = self._radii(X, wavenumbers, failures)
        bg_levels = np.empty((n, p), dtype=np.int64)
        for r in np.unique(radii):
            rows = np.flatnonzero(radii == r)
            bg_levels[rows] = _closed_floor(height[rows], self.levels, int(r))
        bg = lo + bg_levels / self.levels * span
        self.background_ = bg
        self.radius_ = radii
        out = X - bg
        return (np.maximum(out, 0.0) if self.clip_negative else out), wavenumbers


def disk_profile(radius: int) -> np.ndarray:
    """Half-heights ``floor(sqrt(r² − u²))``, ``|u| ≤ r``, of the binary disk of ``radius`` pixels."""
    u = np.arange(-radius, radius + 1)
    return np.floor(np.sqrt(radius**2 - u**2)).astype(np.int64)


def _closed_floor(height: np.ndarray, levels: int, radius: int) -> np.ndarray:
    """Per column, the lowest row of the closed above-curve raster, for curve rows ``height`` ``(m, p)``.

    Every column of the above-curve region is an interval ``[h_i, top]``, and stays one under
    dilation and erosion by a disk, so the binary closing reduces exactly to integer row arithmetic:
    dilating the region lowers each floor to ``min_u (h_{i+u} − s_u)`` and eroding raises it to
    ``max_u (g_{i+u} + s_u)``, with ``s_u`` the disk's half-heights. That is a grey opening of the
    raster heights with the disk profile: identical to ``scipy.ndimage.binary_closing`` of the
    rasterised plot (tested), at the cost of a 1-D filter instead of a 2-D raster. The raster extends
    beyond both ends by repeating the edge columns (the curve is extended, then closed).
    """
    s = disk_profile(radius)[None, :]
    pad = 2 * radius  # the erosion must see the dilation of the extended curve, not an extended dilation
    extended = np.pad(height, ((0, 0), (pad, pad)), mode="edge")
    dilated_floor = ndimage.grey_erosion(extended, structure=s, mode="nearest")
    closed_floor = ndimage.grey_dilation(dilated_floor, structure=s, mode="nearest")
    return np.clip(closed_floor[:, pad : pad + height.shape[1]], 0, levels)
