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
from typing import Annotated, Any, Literal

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
from sensorbot.calibration.uncertainty import UNDETERMINED, CalibrationUncertainty, frame_orientation_ratio
from sensorbot.kinematics.dh import DHRobot
from sensorbot.registry import CALIBRATION
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared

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


def rotation_free_jacobian(
    robot: DHRobot, data: FixedPointData, params: np.ndarray, residual_map: np.ndarray | None = None
) -> np.ndarray:
    """Identification Jacobian of the residuals with rigid rotations of the deviation set removed.

    Rotating the whole arm about its base rotates every deviation vector but leaves every length,
    hence the objective, unchanged; while the deviations are not zero such a parameter (θ₁ of a
    standard-DH arm, α₀ of a modified one) has a non-zero column although it cannot be identified.
    Projecting the columns onto the complement of the three infinitesimal rotations ``ω × r_k``
    makes those columns exactly zero, as they are at an exact fit. ``residual_map`` (``(3n, 3n)``,
    residuals = map @ tip positions) defaults to the plain deviations (Eq. 5.10).
    """
    if residual_map is None:
        residual_map = np.kron(data.centering_matrix(), np.eye(3))
    jp = robot.parameter_jacobian(data.q, params)
    jac = residual_map @ jp.reshape(-1, len(params))
    p = robot.positions(data.q, params)
    rotations = residual_map @ np.stack([np.cross(axis, p).ravel() for axis in np.eye(3)], axis=1)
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

    def linear_map(self) -> np.ndarray:
        """``(3n, 3n)`` matrix taking the stacked tip positions to the residuals (weights held fixed)."""
        if self.whitening is None:
            return np.kron(self.center, np.eye(3))
        n = len(self.group)
        same = (self.group[:, None] == self.group[None, :]).astype(float)
        mix = (same[:, :, None, None] * self.mixing[None]).transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)
        whiten = np.zeros((n, 3, n, 3))
        whiten[np.arange(n), :, np.arange(n), :] = self.whitening.transpose(0, 2, 1)
        return whiten.reshape(3 * n, 3 * n) @ (np.eye(3 * n) - mix)

    def position_covariance(self, params: np.ndarray, noise_half_width: np.ndarray) -> np.ndarray:
        """``(3n, 3n)`` block-diagonal covariance of the tips from uniform joint noise (mm²)."""
        jq = self.robot.with_parameters(params).jacobian(self.data.q)[:, :3, :]
        blocks = jq @ np.diag(noise_half_width**2 / 3.0) @ jq.transpose(0, 2, 1)
        n = len(blocks)
        out = np.zeros((n, 3, n, 3))
        out[np.arange(n), :, np.arange(n), :] = blocks
        return out.reshape(3 * n, 3 * n)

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


#: The most residual evaluations of one ``least_squares`` run.
MaxEvaluations = Annotated[int, Ge(1), Doc("most residual evaluations of one least-squares run")]


@declared
class LeastSquaresStop:
    """When scipy's ``least_squares`` stops (its ``ftol``, ``xtol``, ``gtol``, ``max_nfev``), declared once
    for the least-squares calibrations."""

    ftol: Annotated[float, Ge(0), Doc("relative change of the cost that stops the solver")] = 1e-15
    xtol: Annotated[float, Ge(0), Doc("relative change of the parameters that stops the solver")] = 1e-15
    gtol: Annotated[float, Ge(0), Doc("gradient norm that stops the solver")] = 1e-15
    max_nfev: MaxEvaluations = 2000

    def stop_options(self) -> dict[str, Any]:
        """The stopping keywords of ``scipy.optimize.least_squares``."""
        return {"ftol": self.ftol, "xtol": self.xtol, "gtol": self.gtol, "max_nfev": self.max_nfev}


@CALIBRATION.register("fixed_point_lm")
@declared
class FixedPointLM(LeastSquaresStop, Calibrator):
    """Bounded least squares on the fixed-point deviations with QR/SVD identifiability (seed §5.10).

    ``weighting: joint_noise`` whitens each deviation by the joint noise (half-widths
    ``revolute_noise_rad`` / ``prismatic_noise_mm``) propagated through the arm Jacobian; the same
    half-widths give the linearised covariance of the result. ``weighting: none`` is the seed's
    plain deviation objective.

    ``solution: minimum_change`` (default) calibrates every parameter with a weak Gaussian prior
    around the initial model (standard deviation ``prior_sigma_mm`` for lengths, ``prior_sigma_mm``
    / mean reach for angles): among the models that fit the data equally well it returns the one
    closest to the initial model, and directions the data determine much worse than
    ``prior_sigma_mm`` stay at the initial values (Tikhonov damping; negligible bias where the data
    determine a direction to well under ``prior_sigma_mm``). ``solution: identifiable_subset`` is
    the earlier scheme: calibrate only the parameters a pivoted QR selects, the rest stay fixed.
    """

    length_bound_mm: Annotated[float, Gt(0), Unit("mm"), Doc("half-width of the box around the initial lengths")] = 50.0
    angle_bound_rad: Annotated[float, Gt(0), Unit("rad"), Doc("half-width of the box around the initial angles")] = 0.6
    zero_tolerance: Annotated[float, Ge(0), Doc("relative column norm of an unidentifiable parameter")] = 1e-9
    rank_tolerance: Annotated[float, Ge(0), Doc("pivot |R_kk|/|R_00| below which a parameter is dependent")] = 1e-6
    solution: Annotated[
        Literal["minimum_change", "identifiable_subset"],
        Doc("among equally good fits the one closest to the initial model, or only the QR-selected parameters"),
    ] = "minimum_change"
    prior_sigma_mm: Annotated[float, Gt(0), Unit("mm"), Doc("directions known worse than this stay initial")] = 10.0
    scale_gauge: Annotated[
        Literal["auto", "none"], Doc("hold the size of robots without a prismatic joint (registration scales)")
    ] = "auto"
    scale_gauge_weight: Annotated[float, Ge(0), Doc("weight of the size-holding residual")] = 1.0
    weighting: Annotated[
        Literal["none", "joint_noise"], Doc("whiten deviations by the joint noise; none: plain deviations")
    ] = "joint_noise"
    revolute_noise_rad: Annotated[float, Gt(0), Unit("rad"), Doc("uniform revolute joint noise half-width")] = 1e-3
    prismatic_noise_mm: Annotated[float, Gt(0), Unit("mm"), Doc("uniform prismatic joint noise half-width")] = 1.0
    min_passes: Annotated[int, Ge(1), Doc("re-weight and re-solve at least this often")] = 3
    max_identifications: Annotated[int, Ge(1), Doc("most identification rounds")] = 10
    minimum_change_passes: Annotated[int, Ge(1), Doc("rounds of the minimum-change step")] = 2
    minimum_change_tolerance: Annotated[
        float, Ge(0), Doc("allowed objective rise per held or pinned direction, in noise variances")
    ] = 2.0

    def calibrate(self, robot: DHRobot, data: FixedPointData) -> CalibrationResult:
        data.validate(robot)
        names = robot.parameter_names()
        bounds = bounds_around(robot, self.length_bound_mm, self.angle_bound_rad)
        initial = robot.parameters.ravel().copy()
        params = initial.copy()
        lengths = robot.length_mask()
        reach = float(np.mean(np.linalg.norm(robot.positions(data.q), axis=1)))
        column_scale = np.where(lengths, 1.0, 1.0 / reach)
        joint_noise = robot.joint_noise_scale(self.revolute_noise_rad, self.prismatic_noise_mm)
        problem = DeviationResiduals(robot, data, joint_noise if self.weighting == "joint_noise" else None)
        use_gauge = self.scale_gauge == "auto" and "prismatic" not in robot.joint_types
        minimum_change = self.solution == "minimum_change"
        # Residual units per mm of tip noise: 1 when whitened, else the typical tip-noise std (mm).
        residual_sigma = 1.0 if problem.noise_half_width is not None else tip_noise_sigma(problem, params, joint_noise)
        prior_weight = residual_sigma / (column_scale * self.prior_sigma_mm)  # prior residual per mm or rad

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

        def current_gauge(effective: np.ndarray) -> np.ndarray:
            jac = problem.jacobian(params)
            live = np.linalg.norm(jac * column_scale, axis=0) > 0
            row = gauge_row(effective & live, jac)
            return np.zeros((0, len(params))) if row is None else row[None, :]

        before = mean_deviation(robot, data)
        problem.reweight(params)
        ident = identify(params)
        effective = ident.identifiable.copy()
        lists = EffectiveListHistory([names[k] for k in np.flatnonzero(effective)])
        history: list[dict] = []
        n_eval = 0
        for iteration in range(max(self.max_identifications, self.min_passes)):
            idx = np.flatnonzero(effective)
            constraints = current_gauge(effective)
            params, sol = self._solve(problem, params, initial, idx, constraints, bounds)
            n_eval += int(sol.nfev)
            problem.reweight(params)
            ident = identify(params)
            history.append(self._record(iteration, idx, robot, data, params, ident, sol, "identifiable subset"))
            nxt = lists.update([names[k] for k in np.flatnonzero(ident.identifiable)])
            if nxt is None:
                if iteration + 1 >= self.min_passes:
                    break
                continue
            effective = np.array([n in nxt for n in names])
        solved = np.flatnonzero(effective)
        gauge, pins = current_gauge(effective), np.zeros((0, len(params)))
        if minimum_change:
            params, solved, gauge, pins, n_more = self._minimum_change(
                problem,
                params,
                initial,
                solved,
                column_scale,
                residual_sigma,
                prior_weight,
                bounds,
                current_gauge,
                identify,
                history,
            )
            n_eval += n_more
            ident = identify(params)
        result_robot = robot.with_parameters(params)
        uncertainty = linearised_uncertainty(
            problem, params, solved, joint_noise, residual_sigma, prior_weight, gauge, pins, names
        )
        status = uncertainty.parameter_status()
        if minimum_change:
            calibrated = [n for n in names if status[n] != "not determined"]
        else:
            calibrated = [names[k] for k in solved]
        excluded: dict[str, str] = {}
        for k, name in enumerate(names):
            if name in calibrated:
                continue
            if ident.unidentifiable[k]:
                excluded[name] = "unidentifiable: no effect on the fixed-point deviations (zero Jacobian column)"
            elif minimum_change:
                excluded[name] = "not determined by the fixed-point data: held at the initial value (minimum change)"
            elif ident.dependent[k]:
                excluded[name] = "linearly dependent on the calibrated parameters (pivoted QR)"
            else:
                excluded[name] = "dropped by the effective-list cycle rule"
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
            uncertainty=uncertainty,
        )

    def _minimum_change(
        self,
        problem,
        params,
        initial,
        solved,
        column_scale,
        residual_sigma,
        prior_weight,
        bounds,
        current_gauge,
        identify,
        history,
    ):
        """Among the models that fit equally well, move to the one closest to the initial model.

        Parameters the data do not determine (posterior/prior std ≥ UNDETERMINED) go back to their
        initial values and stay there; of the rest, directions known worse than the prior (σ >
        ``prior_sigma_mm``) are pinned at the initial values; redone at the new point (both change
        with it). "Known" uses the noise the residuals show (a-posteriori variance factor): with
        noise-free data every direction with any effect is determined. The step is kept only if the
        objective rises by at most ``minimum_change_tolerance`` noise variances per held or pinned
        direction (the rise expected if the held values were right is about one each); otherwise
        the identifiable-subset solution stands.
        """
        subset = (params.copy(), solved, current_gauge(np.isin(np.arange(len(params)), solved)))
        r = problem.residuals(params)
        expected = max(len(r) - 3 * problem.n_groups - len(solved), 1)
        noise_variance = max(float(r @ r) / expected, 1e-12)
        sigma = residual_sigma * np.sqrt(noise_variance)
        weight = prior_weight * np.sqrt(noise_variance)
        n_eval, n_fixed = 0, 0
        for _ in range(self.minimum_change_passes):
            gauge = current_gauge(np.ones(len(params), dtype=bool))
            posterior = parameter_posterior(problem, params, sigma, weight, gauge)
            held = np.sqrt(np.clip(np.diag(posterior), 0.0, None)) * weight / sigma >= UNDETERMINED
            params = np.where(held, initial, params)
            solved = np.flatnonzero(~held)
            pins = self._pin_rows(problem, params, column_scale, sigma, gauge, solved)
            start = params - np.linalg.pinv(pins) @ (pins @ (params - initial)) if len(pins) else params
            params, sol = self._solve(
                problem, np.clip(start, *bounds), initial, solved, np.vstack([gauge, pins]), bounds
            )
            n_eval += int(sol.nfev)
            n_fixed = int(held.sum()) + len(pins)
            problem.reweight(params)
            stage = f"minimum change: {int(held.sum())} held, {len(pins)} directions pinned"
            history.append(
                self._record(len(history), solved, problem.robot, problem.data, params, identify(params), sol, stage)
            )
        r_new = problem.residuals(params)
        rise = (float(r_new @ r_new) - float(r @ r)) / noise_variance
        if rise > self.minimum_change_tolerance * max(n_fixed, 1):
            log.info("fixed_point_lm: minimum-change step rejected (objective rose by %.3g noise variances)", rise)
            history[-1]["stage"] += f"; rejected (objective +{rise:.3g} noise variances)"
            params, solved, gauge = subset
            problem.reweight(params)
            return params, solved, gauge, np.zeros((0, len(params))), n_eval
        return params, solved, gauge, pins, n_eval

    def _pin_rows(
        self,
        problem: DeviationResiduals,
        params: np.ndarray,
        column_scale: np.ndarray,
        residual_sigma: float,
        gauge: np.ndarray,
        free: np.ndarray,
    ) -> np.ndarray:
        """Rows ``w · vᵀ`` (over all parameters) for the directions ``v`` of the ``free`` ones the data
        determine worse than the prior.

        A direction (unit vector in mm-scaled parameters, angles × reach) with singular value ``s``
        of the whitened, rotation-free Jacobian is known to ``residual_sigma / s`` mm; above
        ``prior_sigma_mm`` it is pinned, with the weight of the stiffest data direction.
        """
        jac = rotation_free_jacobian(problem.robot, problem.data, params, problem.linear_map())
        scaled = (np.vstack([jac, gauge]) * column_scale)[:, free]
        # Eigenvectors of the normal matrix: every direction, also when there are fewer rows than columns.
        eig, vectors = np.linalg.eigh(scaled.T @ scaled)
        sv, vt = np.sqrt(np.clip(eig[::-1], 0.0, None)), vectors[:, ::-1].T
        weak = sv * self.prior_sigma_mm < residual_sigma
        rows = np.zeros((int(weak.sum()), len(params)))
        rows[:, free] = sv[0] * vt[weak] * column_scale[free]
        return rows

    def _solve(
        self,
        problem: DeviationResiduals,
        params: np.ndarray,
        initial: np.ndarray,
        idx: np.ndarray,
        constraints: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, object]:
        """Least squares over ``params[idx]``: the residuals plus ``constraints @ (p − initial)`` rows."""
        lower, upper = bounds

        def full(x: np.ndarray) -> np.ndarray:
            p = params.copy()
            p[idx] = x
            return p

        def fun(x: np.ndarray) -> np.ndarray:
            p = full(x)
            return np.concatenate([problem.residuals(p), constraints @ (p - initial)])

        def jac(x: np.ndarray) -> np.ndarray:
            return np.vstack([problem.jacobian(full(x))[:, idx], constraints[:, idx]])

        sol = least_squares(
            fun,
            np.clip(params[idx], lower[idx], upper[idx]),
            jac=jac,
            bounds=(lower[idx], upper[idx]),
            method="trf",
            x_scale="jac",
            **self.stop_options(),
        )
        return full(sol.x), sol

    @staticmethod
    def _record(iteration, idx, robot, data, params, ident, sol, stage: str) -> dict:
        return {
            "iteration": iteration,
            "stage": stage,
            "n_calibrated": int(len(idx)),
            "mean_deviation_mm": mean_deviation(robot, data, params),
            "condition_number": ident.condition_number,
            "solver_status": int(sol.status),
        }


def tip_noise_sigma(problem: DeviationResiduals, params: np.ndarray, joint_noise: np.ndarray) -> float:
    """Typical per-axis standard deviation (mm) of a tip position under the joint noise."""
    return float(np.sqrt(np.trace(problem.position_covariance(params, joint_noise)) / (3 * len(problem.data.q))))


def parameter_posterior(
    problem: DeviationResiduals,
    params: np.ndarray,
    residual_sigma: float,
    prior_weight: np.ndarray,
    gauge: np.ndarray,
) -> np.ndarray:
    """What data and the minimum-change prior know together: ``σ² (JᵀJ + GᵀG + Λ)⁻¹`` (mm, rad).

    ``J`` is the whitened, rotation-free Jacobian at ``params`` and ``G`` the scale gauge (a
    convention of the frame, not information).
    """
    jac = rotation_free_jacobian(problem.robot, problem.data, params, problem.linear_map())
    return residual_sigma**2 * np.linalg.inv(jac.T @ jac + gauge.T @ gauge + np.diag(prior_weight**2))


def linearised_uncertainty(
    problem: DeviationResiduals,
    params: np.ndarray,
    solved: np.ndarray,
    joint_noise: np.ndarray,
    residual_sigma: float,
    prior_weight: np.ndarray,
    gauge: np.ndarray,
    pins: np.ndarray,
    names: list[str],
) -> CalibrationUncertainty:
    """The statistics of :mod:`sensorbot.calibration.uncertainty` at the solution ``params``.

    ``solved`` are the indices the solver moved (the rest have zero variance); ``gauge`` and ``pins``
    the noise-free rows the fit added (scale gauge, minimum-change pins); ``prior_weight`` the
    reference prior (residual units per mm or rad) against which "determined" is judged.
    """
    robot, data = problem.robot, problem.data
    residual_map = problem.linear_map()
    jac = rotation_free_jacobian(robot, data, params, residual_map)
    residual_cov = residual_map @ problem.position_covariance(params, joint_noise) @ residual_map.T
    posterior = parameter_posterior(problem, params, residual_sigma, prior_weight, gauge)
    constraint = gauge.T @ gauge + pins.T @ pins
    # The estimate's response to the joint noise: δm = −H⁻¹ Jᵀ δr over the solved parameters, in the
    # directions the data know better than the prior. In a weaker one (left solved when the minimum-change
    # step was refused) the fit is held by the bounds and the nonlinearity, not by the data: H⁻¹ there
    # grows without bound (AESOP: 10⁶ mm on joint3.d) and would swamp the prediction with a noise response
    # the solver never makes.
    j_s = jac[:, solved]
    hessian = j_s.T @ j_s + constraint[np.ix_(solved, solved)]
    # Whitened by the prior, an eigenvalue ≥ 1 is a direction known to at least prior_sigma_mm, the
    # split _pin_rows makes with the singular values.
    prior = np.outer(prior_weight[solved], prior_weight[solved])
    eig, vectors = np.linalg.eigh(hessian / prior)
    known = eig >= 1.0
    gain = ((vectors[:, known] / eig[known]) @ vectors[:, known].T / prior) @ j_s.T
    covariance = np.zeros_like(posterior)
    covariance[np.ix_(solved, solved)] = gain @ residual_cov @ gain.T
    hat = j_s @ gain
    leftover = np.eye(len(hat)) - hat
    r = problem.residuals(params)
    variance_factor = float(r @ r / np.trace(leftover @ residual_cov @ leftover.T))
    prior_sigma = residual_sigma / prior_weight
    frame_ratio = frame_orientation_ratio(robot.with_parameters(params), data.q, posterior, np.diag(prior_sigma**2))
    return CalibrationUncertainty(
        parameter_names=names,
        covariance=covariance,
        posterior=posterior,
        prior_sigma=prior_sigma,
        frame_ratio=frame_ratio,
        variance_factor=variance_factor,
    )
