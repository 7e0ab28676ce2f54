"""Binning / resampling spectra to one common wavenumber axis (seed §3.5.4).

Spectra from different instruments, gratings or calibrations have different axes; chemometrics needs
one. :func:`resample` maps every spectrum onto the axis ``start, start+step, ..., <= stop`` (cm⁻¹),
either by averaging the samples inside each bin (``mode="bin"``, bins of width ``step`` centred on the
axis points, as the seed's binning does) or by linear interpolation (``mode="interpolate"``).

It never extrapolates: a spectrum that does not cover ``[start, stop]`` is either refused (left out,
``coverage="refuse"``) or the common axis is cropped to the range every spectrum covers
(``coverage="crop"``). The returned :class:`ResampleReport` lists refused and cropping spectra by index.

Both modes are linear maps of the intensities, so each distinct input axis gets one sparse
``(n_out, n_in)`` operator applied to all spectra on that axis in one product (no loop over spectra).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

log = logging.getLogger(__name__)

MODES = ("bin", "interpolate")
COVERAGES = ("refuse", "crop")


@dataclass
class ResampleReport:
    """What :func:`resample` did.

    ``kept`` holds the input index of every output row; ``refused`` the spectra left out (with a reason
    each in ``reasons``); ``cropped`` the spectra whose range made the common axis shrink; ``range`` the
    axis actually produced (cm⁻¹) and ``requested`` the one asked for. ``empty_bins`` counts bins
    (over all spectra) that held no sample and were filled by linear interpolation between neighbours.
    """

    n_input: int
    mode: str
    coverage: str
    requested: tuple[float, float]
    range: tuple[float, float]
    step: float
    kept: np.ndarray
    refused: list[int] = field(default_factory=list)
    cropped: list[int] = field(default_factory=list)
    reasons: dict[int, str] = field(default_factory=dict)
    empty_bins: int = 0

    def summary(self) -> str:
        parts = [
            f"{len(self.kept)}/{self.n_input} spectra on {self.range[0]:g}..{self.range[1]:g} cm^-1 "
            f"step {self.step:g} ({self.mode})"
        ]
        if self.refused:
            parts.append(f"refused {self.refused}")
        if self.cropped:
            parts.append(f"axis cropped from {self.requested[0]:g}..{self.requested[1]:g} by {self.cropped}")
        if self.empty_bins:
            parts.append(f"{self.empty_bins} empty bins interpolated")
        return "; ".join(parts)


def common_axis(start: float, stop: float, step: float) -> np.ndarray:
    """``start, start+step, ...`` up to ``stop`` inclusive (within 1e-9 of a step)."""
    if not (np.isfinite(start) and np.isfinite(stop) and np.isfinite(step)):
        raise ValueError(f"start/stop/step must be finite, got {start}, {stop}, {step}")
    if step <= 0:
        raise ValueError(f"step must be > 0 cm^-1, got {step}")
    if stop <= start:
        raise ValueError(f"stop ({stop}) must be greater than start ({start})")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(n, dtype=np.float64)


def interpolation_operator(w_in: np.ndarray, axis: np.ndarray) -> sparse.csr_matrix:
    """Sparse ``(len(axis), len(w_in))`` linear interpolation matrix; ``axis`` lies in ``w_in``'s range."""
    p = w_in.size
    idx = np.clip(np.searchsorted(w_in, axis, side="right") - 1, 0, p - 2)
    t = np.clip((axis - w_in[idx]) / (w_in[idx + 1] - w_in[idx]), 0.0, 1.0)
    rows = np.repeat(np.arange(axis.size), 2)
    cols = np.column_stack([idx, idx + 1]).ravel()
    vals = np.column_stack([1.0 - t, t]).ravel()
    return sparse.csr_matrix((vals, (rows, cols)), shape=(axis.size, p))


def bin_operator(w_in: np.ndarray, axis: np.ndarray, step: float) -> tuple[sparse.csr_matrix, int]:
    """Sparse bin-averaging matrix (bins ``[c - step/2, c + step/2)``) and the number of empty bins.

    An empty bin (input coarser than ``step``) gets the interpolation row instead, so the output is
    still defined without extrapolating.
    """
    n = axis.size
    b = np.floor((w_in - (axis[0] - step / 2)) / step).astype(np.int64)
    inside = (b >= 0) & (b < n)
    cols = np.flatnonzero(inside)
    b = b[inside]
    counts = np.bincount(b, minlength=n)
    op = sparse.csr_matrix((1.0 / counts[b], (b, cols)), shape=(n, w_in.size))
    empty = np.flatnonzero(counts == 0)
    if empty.size:
        interp = interpolation_operator(w_in, axis)
        keep = sparse.diags((counts > 0).astype(float))
        fill = sparse.diags((counts == 0).astype(float))
        op = (keep @ op + fill @ interp).tocsr()
    return op, int(empty.size)


def _as_spectra(
    wavenumbers: np.ndarray | Sequence[np.ndarray], intensities: np.ndarray | Sequence[np.ndarray]
) -> tuple[list[np.ndarray], list[np.ndarray], list[int]]:
    """Group the inputs by axis: the distinct axes, a 2-D block for each, and the group of every input."""
    if isinstance(wavenumbers, np.ndarray) and wavenumbers.size == 0 or len(wavenumbers) == 0:
        raise ValueError("no spectra to resample")
    if isinstance(wavenumbers, np.ndarray) and wavenumbers.ndim == 1 and np.ndim(wavenumbers[0]) == 0:
        X = np.asarray(intensities, dtype=np.float64)
        X = X[None, :] if X.ndim == 1 else X
        if X.ndim != 2 or X.shape[1] != wavenumbers.size:
            raise ValueError(f"intensities of shape {X.shape} do not match {wavenumbers.size} wavenumbers")
        return [np.asarray(wavenumbers, dtype=np.float64)], [X], [0] * X.shape[0]
    ws = [np.asarray(w, dtype=np.float64) for w in wavenumbers]
    ys = [np.asarray(y, dtype=np.float64) for y in intensities]
    if len(ws) != len(ys):
        raise ValueError(f"{len(ws)} wavenumber arrays for {len(ys)} intensity arrays")
    keys: dict[tuple[int, bytes], int] = {}
    axes: list[np.ndarray] = []
    members: list[list[int]] = []
    group_of: list[int] = []
    for i, (w, y) in enumerate(zip(ws, ys, strict=True)):
        if w.ndim != 1 or y.shape != w.shape:
            raise ValueError(f"spectrum {i}: {w.shape} wavenumbers for intensities of shape {y.shape}")
        key = (w.size, w.tobytes())
        if key not in keys:
            keys[key] = len(axes)
            axes.append(w)
            members.append([])
        group_of.append(keys[key])
        members[keys[key]].append(i)
    blocks = [np.vstack([ys[i] for i in m]) for m in members]
    return axes, blocks, group_of


def resample(
    wavenumbers: np.ndarray | Sequence[np.ndarray],
    intensities: np.ndarray | Sequence[np.ndarray],
    start: float,
    stop: float,
    step: float,
    mode: str = "bin",
    coverage: str = "refuse",
) -> tuple[np.ndarray, np.ndarray, ResampleReport]:
    """Put spectra on the common axis ``start..stop`` (cm⁻¹) with spacing ``step`` (cm⁻¹).

    ``wavenumbers`` is one shared ascending axis ``(p,)`` with ``intensities`` ``(n, p)``, or a sequence
    of per-spectrum axes with a matching sequence of intensity arrays. Returns ``(axis, X, report)``
    where ``X`` is ``(n_kept, len(axis))``. Raises ``ValueError`` for bad arguments, non-finite
    intensities, unsorted axes, or when no spectrum is left.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if coverage not in COVERAGES:
        raise ValueError(f"coverage must be one of {COVERAGES}, got {coverage!r}")
    start, stop, step = float(start), float(stop), float(step)
    axis = common_axis(start, stop, step)
    axes, blocks, group_of = _as_spectra(wavenumbers, intensities)
    n = len(group_of)
    for g, (w, X) in enumerate(zip(axes, blocks, strict=True)):
        first = group_of.index(g)
        if w.size < 2 or np.any(np.diff(w) <= 0) or not np.all(np.isfinite(w)):
            raise ValueError(f"spectrum {first}: wavenumbers must be finite, strictly ascending, >= 2 points")
        if not np.all(np.isfinite(X)):
            row = int(np.argwhere(~np.isfinite(X))[0][0])
            bad = [i for i in range(n) if group_of[i] == g][row]
            raise ValueError(f"spectrum {bad}: intensities contain NaN or inf")

    tol = 1e-6 * step
    lo = np.array([axes[g][0] for g in group_of])
    hi = np.array([axes[g][-1] for g in group_of])
    short = (lo > axis[0] + tol) | (hi < axis[-1] - tol)
    report = ResampleReport(
        n_input=n,
        mode=mode,
        coverage=coverage,
        requested=(float(axis[0]), float(axis[-1])),
        range=(float(axis[0]), float(axis[-1])),
        step=step,
        kept=np.arange(n),
    )
    if coverage == "refuse":
        report.refused = np.flatnonzero(short).tolist()
        report.reasons = {
            i: f"covers {lo[i]:g}..{hi[i]:g} cm^-1, not {axis[0]:g}..{axis[-1]:g}" for i in report.refused
        }
        report.kept = np.flatnonzero(~short)
        if report.kept.size == 0:
            raise ValueError(
                f"no spectrum covers {axis[0]:g}..{axis[-1]:g} cm^-1 (ranges from {lo.max():g} to "
                f"{hi.min():g} are covered by all); narrow the range or use coverage='crop'"
            )
    elif short.any():
        report.cropped = np.flatnonzero(short).tolist()
        k0 = int(np.ceil((lo.max() - start) / step - 1e-9)) if lo.max() > axis[0] + tol else 0
        k1 = int(np.floor((hi.min() - start) / step + 1e-9)) if hi.min() < axis[-1] - tol else axis.size - 1
        if k1 - k0 < 1:
            raise ValueError(
                f"the spectra share no range of two or more axis points inside {start:g}..{stop:g} cm^-1 "
                f"(common coverage {lo.max():g}..{hi.min():g})"
            )
        axis = axis[k0 : k1 + 1]
        report.range = (float(axis[0]), float(axis[-1]))
    if report.refused or report.cropped:
        log.warning("resample: %s", report.summary())

    out = np.empty((n, axis.size))
    group_arr = np.asarray(group_of)
    for g, (w, X) in enumerate(zip(axes, blocks, strict=True)):
        rows = np.flatnonzero(group_arr == g)
        keep_in_group = np.isin(rows, report.kept)
        if not keep_in_group.any():
            continue
        if mode == "bin":
            op, empty = bin_operator(w, axis, step)
            report.empty_bins += empty * int(keep_in_group.sum())
        else:
            op = interpolation_operator(w, axis)
        out[rows[keep_in_group]] = (op @ X[keep_in_group].T).T
    return axis, out[report.kept], report
