"""Fiducial (paired-point) registration of tracker/arm coordinates to image coordinates, and pivot calibration.

The seed (§4.4.3) touched seven skull fiducials with the probe and found ``S_T_B`` by an iterative
Levenberg–Marquardt pair-point fit; §4.4.7 registered the camera the same way. Here both ways:

* ``closed_form`` — the SVD (Arun/Kabsch) solution via ``scipy.spatial.transform.Rotation.align_vectors``;
  with ``scale`` the least-squares isotropic scale given that rotation (Umeyama).
* ``lm`` — ``scipy.optimize.least_squares(method="lm")`` on rotation vector, translation (and log
  scale) from a few starting rotations, as the seed did.

Errors (Fitzpatrick, West & Maurer 1998): FRE per fiducial and RMS; the expected TRE at targets,
``TRE²(r) = FLE²/N · (1 + ⅓ Σ_k d_k²/f_k²)`` (their Eq. 46), with FLE² estimated from the fit as
``N/(N−2) · FRE²`` (their Eq. 10) unless given. Outliers are found by leave-one-out: a fiducial whose
error under the fit *without it* exceeds ``outlier_factor`` × the RMS FRE of that fit (and
``outlier_min_mm``) is flagged and the fit repeated without it.

Pivot calibration: a tool rotated about a fixed point gives ``R_i p_tip + t_i = p_pivot`` for every
pose; the linear least-squares solution gives the tip offset (tool frame), the pivot (tracker frame)
and the RMS residual.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from sensorbot.registry import REGISTRATION
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared

Method = Literal["closed_form", "lm"]


@dataclass(frozen=True)
class FiducialFit:
    """A fit ``fixed ≈ s·R·moving + t``: ``matrix`` is the 4×4 (scale folded into the rotation block)."""

    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    moving: np.ndarray
    fixed: np.ndarray
    used: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = self.scale * self.rotation
        out[:3, 3] = self.translation
        return out

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map moving-space points ``(n, 3)`` into the fixed (image) space."""
        return self.scale * np.atleast_2d(points) @ self.rotation.T + self.translation

    @property
    def fre_per_fiducial_mm(self) -> np.ndarray:
        """Distance of every fiducial (including excluded ones) from its mapped partner, mm."""
        return np.linalg.norm(self.apply(self.moving) - self.fixed, axis=1)

    @property
    def fre_rms_mm(self) -> float:
        """RMS FRE over the fiducials the fit used, mm."""
        return float(np.sqrt(np.mean(self.fre_per_fiducial_mm[self.used] ** 2)))

    @property
    def outliers(self) -> np.ndarray:
        """Indices of fiducials excluded as outliers."""
        return np.flatnonzero(~self.used)

    def expected_fle_squared(self) -> float:
        """FLE² estimated from the fit: N/(N−2)·FRE² (Fitzpatrick 1998, Eq. 10)."""
        n = int(self.used.sum())
        if n <= 2:
            raise ValueError("FLE cannot be estimated from fewer than 3 fiducials")
        return n / (n - 2) * self.fre_rms_mm**2

    def tre_mm(self, targets: np.ndarray, fle_rms_mm: float | None = None) -> np.ndarray:
        """Expected RMS TRE (mm) at image-space ``targets`` ``(n, 3)`` (Fitzpatrick 1998, Eq. 46)."""
        fle2 = self.expected_fle_squared() if fle_rms_mm is None else fle_rms_mm**2
        return np.sqrt(expected_tre_squared(self.fixed[self.used], fle2, targets))


def _distance_from_axes(points: np.ndarray, centroid: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """``(n, 3)`` distances of points from the three lines through ``centroid`` along ``axes`` columns."""
    rel = points - centroid
    along = rel @ axes
    return np.sqrt(np.maximum(np.sum(rel**2, axis=1)[:, None] - along**2, 0.0))


def expected_tre_squared(fiducials: np.ndarray, fle_squared: float, targets: np.ndarray) -> np.ndarray:
    """Fitzpatrick's expected TRE² at ``targets`` for ``fiducials`` ``(N, 3)`` and FLE² (mm²)."""
    centroid = fiducials.mean(axis=0)
    _, axes = np.linalg.eigh(np.cov((fiducials - centroid).T))
    f2 = np.mean(_distance_from_axes(fiducials, centroid, axes) ** 2, axis=0)
    d2 = _distance_from_axes(np.atleast_2d(targets), centroid, axes) ** 2
    return fle_squared / len(fiducials) * (1.0 + np.sum(d2 / f2, axis=1) / 3.0)


def _closed_form(moving: np.ndarray, fixed: np.ndarray, scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    cm, cf = moving.mean(axis=0), fixed.mean(axis=0)
    a, b = moving - cm, fixed - cf
    rotation = Rotation.align_vectors(b, a)[0].as_matrix()
    s = float(np.sum(b * (a @ rotation.T)) / np.sum(a**2)) if scale else 1.0
    return rotation, cf - s * rotation @ cm, s


def _levenberg_marquardt(moving: np.ndarray, fixed: np.ndarray, scale: bool) -> tuple[np.ndarray, np.ndarray, float]:
    def residuals(x: np.ndarray) -> np.ndarray:
        s = np.exp(x[6]) if scale else 1.0
        return (s * Rotation.from_rotvec(x[:3]).apply(moving) + x[3:6] - fixed).ravel()

    # LM is local: start it from the closed-form optimum (Arun/Horn). Four blind starts (identity and
    # half turns) took 1.2 s for seven fiducials with outlier tests, and 47 s inside a busy session,
    # during which the tracking stream stalled.
    rotation, translation, s0 = _closed_form(moving, fixed, scale)
    x0 = np.concatenate([Rotation.from_matrix(rotation).as_rotvec(), translation, [np.log(s0)]])
    if not scale:
        x0 = x0[:6]
    best = least_squares(residuals, x0, method="lm", xtol=1e-12, ftol=1e-12)
    s = float(np.exp(best.x[6])) if scale else 1.0
    return Rotation.from_rotvec(best.x[:3]).as_matrix(), best.x[3:6], s


def fit_fiducials(
    moving: np.ndarray,
    fixed: np.ndarray,
    method: Method = "closed_form",
    scale: bool = False,
    used: np.ndarray | None = None,
) -> FiducialFit:
    """Fit ``fixed ≈ s·R·moving + t`` over the ``used`` fiducials (all by default); ≥ 3 needed."""
    moving = np.asarray(moving, dtype=float).reshape(-1, 3)
    fixed = np.asarray(fixed, dtype=float).reshape(-1, 3)
    if moving.shape != fixed.shape:
        raise ValueError(f"moving {moving.shape} and fixed {fixed.shape} fiducials differ in number")
    used = np.ones(len(moving), dtype=bool) if used is None else np.asarray(used, dtype=bool)
    if used.sum() < 3:
        raise ValueError(f"registration needs at least 3 fiducials, got {int(used.sum())}")
    solve = {"closed_form": _closed_form, "lm": _levenberg_marquardt}.get(method)
    if solve is None:
        raise ValueError(f"unknown registration method {method!r}; expected 'closed_form' or 'lm'")
    rotation, translation, s = solve(moving[used], fixed[used], scale)
    return FiducialFit(rotation, np.asarray(translation, dtype=float), s, moving, fixed, used)


def leave_one_out_errors_mm(fit: FiducialFit, method: Method = "closed_form", scale: bool = False) -> np.ndarray:
    """For each used fiducial: its error under the fit made without it (NaN for excluded ones), mm."""
    out = np.full(len(fit.moving), np.nan)
    for i in np.flatnonzero(fit.used):
        without = fit.used.copy()
        without[i] = False
        if without.sum() < 3:
            continue
        refit = fit_fiducials(fit.moving, fit.fixed, method, scale, without)
        out[i] = float(np.linalg.norm(refit.apply(fit.moving[i]) - fit.fixed[i]))
    return out


@REGISTRATION.register("fiducial")
@declared
class FiducialRegistration:
    """Paired-point registration with FRE/TRE reporting and leave-one-out outlier rejection.

    ``method``: ``closed_form`` or ``lm`` (seed); ``scale``: similarity instead of rigid.
    ``outlier_factor`` (× RMS FRE of the fit without the candidate) and ``outlier_min_mm`` decide
    when a fiducial is excluded; at most ``max_outliers`` are, and never below 4 fiducials kept.
    """

    method: Method = "closed_form"
    scale: Annotated[bool, Doc("fit a similarity (isotropic scale) instead of a rigid transform")] = False
    outlier_factor: Annotated[float, Gt(1), Doc("× the refit's RMS FRE a leave-one-out error must exceed")] = 4.0
    outlier_min_mm: Annotated[float, Ge(0), Unit("mm"), Doc("least leave-one-out error that excludes a fiducial")] = 2.0
    max_outliers: Annotated[int, Ge(0), Doc("most fiducials excluded")] = 1

    def fit(self, moving: np.ndarray, fixed: np.ndarray) -> FiducialFit:
        fit = fit_fiducials(moving, fixed, self.method, self.scale)
        for _ in range(self.max_outliers):
            if fit.used.sum() <= 4:
                break
            loo = leave_one_out_errors_mm(fit, self.method, self.scale)
            worst = int(np.nanargmax(loo))
            without = fit.used.copy()
            without[worst] = False
            refit = fit_fiducials(fit.moving, fit.fixed, self.method, self.scale, without)
            if loo[worst] <= max(self.outlier_min_mm, self.outlier_factor * refit.fre_rms_mm):
                break
            fit = refit
        return fit


@dataclass(frozen=True)
class PivotResult:
    """Tip offset in the tool frame and pivot point in the tracker frame (mm), RMS residual (mm)."""

    tip_offset_mm: np.ndarray
    pivot_mm: np.ndarray
    rms_mm: float


def pivot_calibration(poses: np.ndarray) -> PivotResult:
    """Least-squares pivot calibration from tool poses ``(n, 4, 4)`` (tracker from tool, mm), n ≥ 3.

    Solves ``[R_i  −I] [p_tip; p_pivot] = −t_i`` stacked over all poses (one ``lstsq``).
    """
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) < 3:
        raise ValueError(f"pivot calibration needs at least 3 poses of shape (4, 4), got {poses.shape}")
    n = len(poses)
    a = np.concatenate([poses[:, :3, :3], -np.broadcast_to(np.eye(3), (n, 3, 3))], axis=2).reshape(3 * n, 6)
    b = -poses[:, :3, 3].reshape(3 * n)
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    residual = (a @ x - b).reshape(n, 3)
    return PivotResult(x[:3], x[3:], float(np.sqrt(np.mean(np.sum(residual**2, axis=1)))))
