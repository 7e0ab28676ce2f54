"""``fixed_point_lm``: the seed's objective solved by bounded least squares with Jacobian identifiability.

The seed's future work (§5.10): the same fixed-point objective (tip deviations from the estimated
fixed points, Eq. 5.9–5.11, here as least-squares residuals) minimised by a Jacobian-based
trust-region method (scipy ``least_squares``, bounded to a box around the initial model: by
default ±50 mm / ±0.6 rad, wider than the seed's ±2 cm / ±0.3 rad because parameters frozen as
dependent can force the others along a longer path; with the seed's box the MicroScribe stalls at a
bound), with the identifiable parameters chosen from a column-pivoted QR of the exact
identification Jacobian (§5.3.2.2) instead of perturbation. Rigid rotations of the whole deviation
set are projected out first, since they leave the objective unchanged. The identification is
redone at each solution until the list is stable (the seed's high-level loop, §5.4.4.1, with its
cycle rule).

By default (``weighting: joint_noise``) each deviation is whitened by its joint-noise covariance
(errors in variables); with ``weighting: none`` the residuals are the plain deviations.

Closed-loop data cannot fix the robot's scale unless a prismatic joint measures a length
(seed §5.3.4.1): shrinking every length shrinks every deviation, so an unconstrained least-squares
fit drifts towards a smaller robot. With ``scale_gauge: auto`` a robot without a moving prismatic
joint gets one extra residual, ``w · u·(l − l₀)`` with ``u = l₀/|l₀|`` over its identifiable lengths,
which holds its overall size at the initial model's while leaving every shape change free; the
registration's scale factor then absorbs the size error (§5.4.6).
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.optimize import least_squares

from sensorbot.calibration.fixed_point import (
    CalibrationResult,
    Calibrator,
    EffectiveListHistory,
    FixedPointData,
    bounds_around,
    mean_deviation,
)
from sensorbot.calibration.identifiability import QRIdentification, identify_by_qr
from sensorbot.kinematics.dh import DHRobot
from sensorbot.registry import CALIBRATION

log = logging.getLogger(__name__)


def scale_gauge_row(robot: DHRobot, lengths: np.ndarray) -> np.ndarray | None:
    """Unit row ``u`` over the given length parameters that fixes the robot's size.

    ``None`` when a prismatic joint measures the scale. Only lengths that affect the deviations may
    enter, otherwise a base offset could satisfy the gauge instead of the size.
    """
    if "prismatic" in robot.joint_types:
        return None
    row = np.where(lengths, robot.parameters.ravel(), 0.0)
    norm = np.linalg.norm(row)
    return row / norm if norm > 0 else None


def rotation_free_jacobian(robot: DHRobot, data: FixedPointData, params: np.ndarray) -> np.ndarray:
    """Identification Jacobian of the deviations with rigid rotations of the deviation set removed.

    Rotating the whole arm about its base rotates every deviation vector but leaves every length,
    hence the objective, unchanged; while the deviations are not zero such a parameter (θ₁ of a
    standard-DH arm, α₀ of a modified one) has a non-zero column although it cannot be identified.
    Projecting the columns onto the complement of the three infinitesimal rotations ``ω × r_k``
    makes those columns exactly zero, as they are at an exact fit.
    """
    center = data.centering_matrix()
    jac = np.einsum("ij,jkl->ikl", center, robot.parameter_jacobian(data.q, params)).reshape(-1, len(params))
    r = center @ robot.positions(data.q, params)
    rotations = np.stack([np.cross(axis, r).ravel() for axis in np.eye(3)], axis=1)
    if np.linalg.norm(rotations) == 0:
        return jac
    basis, sv, _ = np.linalg.svd(rotations, full_matrices=False)
    basis = basis[:, sv > 1e-12 * sv[0]]
    return jac - basis @ (basis.T @ jac)


class DeviationResiduals:
    """Residuals and exact Jacobian of the fixed-point deviations, optionally whitened.

    Unweighted, the residuals are the deviations of Eq. 5.10 (mm). With joint-noise weights, each
    configuration's deviation is whitened by its position covariance ``J_q Σ_q J_qᵀ`` (Σ_q from the
    joint noise half-widths, uniform distribution) and the fixed point is the matching weighted
    mean: the errors-in-variables (maximum-likelihood to first order) version of the same fit.
    """

    def __init__(self, robot: DHRobot, data: FixedPointData, noise_half_width: np.ndarray | None) -> None:
        self.robot = robot
        self.data = data
        self.noise_half_width = noise_half_width
        self.center = data.centering_matrix()
        _, self.group = np.unique(data.point, return_inverse=True)
        self.n_groups = int(self.group.max()) + 1
        self.whitening: np.ndarray | None = None
        self.mixing: np.ndarray | None = None

    def reweight(self, params: np.ndarray) -> None:
        """Recompute the per-configuration whitening at ``params`` (no-op when unweighted)."""
        if self.noise_half_width is None:
            return
        model = self.robot.with_parameters(params)
        jq = model.jacobian(self.data.q)[:, :3, :]
        cov_q = np.diag(self.noise_half_width**2 / 3.0)
        cov = jq @ cov_q @ jq.transpose(0, 2, 1)
        # A floor keeps configurations near singularities from taking all the weight.
        cov += 1e-6 * np.trace(cov, axis1=1, axis2=2).mean() * np.eye(3)
        weight = np.linalg.inv(cov)
        self.whitening = np.linalg.cholesky(weight)  # weight = L Lᵀ; residual = Lᵀ (p − c)
        total = np.zeros((self.n_groups, 3, 3))
        np.add.at(total, self.group, weight)
        self.mixing = np.linalg.solve(total[self.group], weight)  # c_i = Σ_k mixing_k p_k

    def _group_sum(self, values: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n_groups, *values.shape[1:]))
        np.add.at(out, self.group, values)
        return out[self.group]

    def residuals(self, params: np.ndarray) -> np.ndarray:
        pos = self.robot.positions(self.data.q, params)
        if self.whitening is None:
            return (self.center @ pos).ravel()
        fixed = self._group_sum(np.einsum("kab,kb->ka", self.mixing, pos))
        return np.einsum("kba,kb->ka", self.whitening, pos - fixed).ravel()

    def jacobian(self, params: np.ndarray) -> np.ndarray:
        jp = self.robot.parameter_jacobian(self.data.q, params)  # (n, 3, n_params)
        if self.whitening is None:
            return np.einsum("ij,jkl->ikl", self.center, jp).reshape(-1, jp.shape[2])
        fixed = self._group_sum(np.einsum("kab,kbl->kal", self.mixing, jp))
        return np.einsum("kba,kbl->kal", self.whitening, jp - fixed).reshape(-1, jp.shape[2])


@CALIBRATION.register("fixed_point_lm")
class FixedPointLM(Calibrator):
    """Bounded least squares on the fixed-point deviations with QR/SVD identifiability (seed §5.10).

    ``weighting: joint_noise`` whitens each deviation by the joint noise (half-widths
    ``revolute_noise_rad`` / ``prismatic_noise_mm``) propagated through the arm Jacobian; only the
    ratio of the two matters. ``weighting: none`` is the seed's plain deviation objective.
    """

    def __init__(
        self,
        length_bound_mm: float = 50.0,
        angle_bound_rad: float = 0.6,
        zero_tolerance: float = 1e-9,
        rank_tolerance: float = 1e-6,
        scale_gauge: str = "auto",
        scale_gauge_weight: float = 1.0,
        weighting: str = "joint_noise",
        revolute_noise_rad: float = 1e-3,
        prismatic_noise_mm: float = 1.0,
        min_passes: int = 3,
        max_identifications: int = 10,
        ftol: float = 1e-15,
        xtol: float = 1e-15,
        gtol: float = 1e-15,
        max_nfev: int = 2000,
    ) -> None:
        if length_bound_mm <= 0 or angle_bound_rad <= 0:
            raise ValueError("length_bound_mm and angle_bound_rad must be positive")
        if scale_gauge not in ("auto", "none"):
            raise ValueError(f"scale_gauge: {scale_gauge!r}; expected 'auto' or 'none'")
        if weighting not in ("none", "joint_noise"):
            raise ValueError(f"weighting: {weighting!r}; expected 'none' or 'joint_noise'")
        self.length_bound_mm = length_bound_mm
        self.angle_bound_rad = angle_bound_rad
        self.zero_tolerance = zero_tolerance
        self.rank_tolerance = rank_tolerance
        self.scale_gauge = scale_gauge
        self.scale_gauge_weight = scale_gauge_weight
        self.weighting = weighting
        self.revolute_noise_rad = revolute_noise_rad
        self.prismatic_noise_mm = prismatic_noise_mm
        self.min_passes = min_passes
        self.max_identifications = max_identifications
        self.ftol = ftol
        self.xtol = xtol
        self.gtol = gtol
        self.max_nfev = max_nfev

    def calibrate(self, robot: DHRobot, data: FixedPointData) -> CalibrationResult:
        data.validate(robot)
        names = robot.parameter_names()
        lower, upper = bounds_around(robot, self.length_bound_mm, self.angle_bound_rad)
        initial = robot.parameters.ravel().copy()
        params = initial.copy()
        lengths = robot.length_mask()
        reach = float(np.mean(np.linalg.norm(robot.positions(data.q), axis=1)))
        column_scale = np.where(lengths, 1.0, 1.0 / reach)
        noise = (
            robot.joint_noise_scale(self.revolute_noise_rad, self.prismatic_noise_mm)
            if self.weighting == "joint_noise"
            else None
        )
        problem = DeviationResiduals(robot, data, noise)
        use_gauge = self.scale_gauge == "auto" and "prismatic" not in robot.joint_types

        def gauge_row(effective: np.ndarray, jac: np.ndarray) -> np.ndarray | None:
            row = scale_gauge_row(robot, lengths & effective) if use_gauge else None
            if row is None:
                return None
            # Weighted like a typical length column of the data Jacobian.
            typical = np.sqrt(np.mean(np.sum(jac[:, lengths & effective] ** 2, axis=0)))
            return self.scale_gauge_weight * typical * row

        def identify(p: np.ndarray) -> QRIdentification:
            jac = rotation_free_jacobian(robot, data, p)
            live = np.linalg.norm(jac * column_scale, axis=0) > 0
            return identify_by_qr(
                jac,
                np.ones(len(p), dtype=bool),
                column_scale,
                self.zero_tolerance,
                self.rank_tolerance,
                extra_rows=gauge_row(live, jac),
            )

        before = mean_deviation(robot, data)
        problem.reweight(params)
        ident = identify(params)
        effective = ident.identifiable.copy()
        lists = EffectiveListHistory([names[k] for k in np.flatnonzero(effective)])
        history: list[dict] = []
        n_eval = 0
        for iteration in range(max(self.max_identifications, self.min_passes)):
            idx = np.flatnonzero(effective)
            gauge = gauge_row(effective, problem.jacobian(params))

            def fun(x: np.ndarray, idx: np.ndarray = idx, gauge: np.ndarray | None = gauge) -> np.ndarray:
                p = params.copy()
                p[idx] = x
                r = problem.residuals(p)
                return r if gauge is None else np.append(r, gauge @ (p - initial))

            def jac(x: np.ndarray, idx: np.ndarray = idx, gauge: np.ndarray | None = gauge) -> np.ndarray:
                p = params.copy()
                p[idx] = x
                j = problem.jacobian(p)[:, idx]
                return j if gauge is None else np.vstack([j, gauge[idx]])

            sol = least_squares(
                fun,
                np.clip(params[idx], lower[idx], upper[idx]),
                jac=jac,
                bounds=(lower[idx], upper[idx]),
                method="trf",
                x_scale="jac",
                ftol=self.ftol,
                xtol=self.xtol,
                gtol=self.gtol,
                max_nfev=self.max_nfev,
            )
            n_eval += int(sol.nfev)
            params[idx] = sol.x
            problem.reweight(params)
            ident = identify(params)
            history.append(
                {
                    "iteration": iteration,
                    "n_calibrated": int(idx.size),
                    "mean_deviation_mm": mean_deviation(robot, data, params),
                    "condition_number": ident.condition_number,
                    "solver_status": int(sol.status),
                }
            )
            nxt = lists.update([names[k] for k in np.flatnonzero(ident.identifiable)])
            if nxt is None:
                if iteration + 1 >= self.min_passes:
                    break
                continue
            effective = np.array([n in nxt for n in names])
        calibrated = [names[k] for k in np.flatnonzero(effective)]
        excluded: dict[str, str] = {}
        for k, name in enumerate(names):
            if effective[k]:
                continue
            if ident.unidentifiable[k]:
                excluded[name] = "unidentifiable: no effect on the fixed-point deviations (zero Jacobian column)"
            elif ident.dependent[k]:
                excluded[name] = "linearly dependent on the calibrated parameters (pivoted QR)"
            else:
                excluded[name] = "dropped by the effective-list cycle rule"
        result_robot = robot.with_parameters(params)
        after = mean_deviation(result_robot, data)
        log.info(
            "fixed_point_lm: %d parameters calibrated, mean deviation %.4g -> %.4g mm", len(calibrated), before, after
        )
        return CalibrationResult(
            robot=result_robot,
            calibrated=calibrated,
            excluded=excluded,
            mean_deviation_before_mm=before,
            mean_deviation_after_mm=after,
            n_evaluations=n_eval,
            condition_number=ident.condition_number,
            history=history,
        )
