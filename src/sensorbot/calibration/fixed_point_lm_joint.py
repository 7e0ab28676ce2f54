"""``fixed_point_lm_joint``: fixed-point calibration and registration solved as one least-squares problem.

Beyond the seed's protocol (§5.4: calibrate from the fixed points, then register the calibrated
model with separate points): the registration readings — joint configurations at fiducials whose
coordinates in the target frame are known — enter the calibration as data. The unknowns are the DH
parameters that :class:`~sensorbot.calibration.fixed_point_lm.FixedPointLM` calibrates (started
from its solution, the parameters it holds stay held) and the similarity target → base
``y ↦ s R y + t``; each registration residual is the tip minus the mapped fiducial, whitened by
the joint noise propagated to the tip (plus ``target_noise_mm`` of the fiducial coordinates, scaled
into the base frame). The registration then also informs the model, and the model error of the
registration points no longer goes into the similarity unchecked.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from sensorbot.calibration.fixed_point import CalibrationResult, FixedPointData, bounds_around
from sensorbot.calibration.fixed_point_lm import DeviationResiduals, FixedPointLM
from sensorbot.calibration.registration import RegistrationReadings, Similarity, check_registration_points, umeyama
from sensorbot.kinematics.dh import DHRobot
from sensorbot.registry import CALIBRATION
from sensorbot.registry.declare import Doc, Ge, Unit, declared


def similarity_of(x: np.ndarray, start: Similarity) -> Similarity:
    """Target → base similarity from ``x`` = (t, rotation-vector increment on ``start``, log scale)."""
    rotation = Rotation.from_rotvec(x[3:6]).as_matrix() @ start.rotation
    return Similarity(rotation=rotation, translation=x[:3], scale=float(start.scale * np.exp(x[6])))


def invert(similarity: Similarity) -> Similarity:
    """The inverse similarity ``p ↦ (Rᵀ (p − t)) / s``."""
    rt = similarity.rotation.T
    return Similarity(
        rotation=rt, translation=-(rt @ similarity.translation) / similarity.scale, scale=1.0 / similarity.scale
    )


@CALIBRATION.register("fixed_point_lm_joint")
@declared
class FixedPointLMJoint(FixedPointLM):
    """Fixed-point calibration with the registration readings as data (model and similarity jointly).

    Takes every ``fixed_point_lm`` parameter plus ``target_noise_mm`` (standard deviation of each
    fiducial coordinate, mm). Without registration readings it is ``fixed_point_lm``.
    """

    uses_registration = True

    target_noise_mm: Annotated[float, Ge(0), Unit("mm"), Doc("std of each target-frame fiducial coordinate")] = 0.0

    def calibrate(
        self, robot: DHRobot, data: FixedPointData, registration: RegistrationReadings | None = None
    ) -> CalibrationResult:
        seed_result = super().calibrate(robot, data)
        if registration is None:
            return seed_result
        q_reg = np.atleast_2d(np.asarray(registration.q, dtype=float))
        target = np.asarray(registration.target, dtype=float)
        check_registration_points(seed_result.robot.positions(q_reg), target)
        names = robot.parameter_names()
        free = np.array([names.index(n) for n in seed_result.calibrated], dtype=int)
        initial = robot.parameters.ravel()
        lower, upper = bounds_around(robot, self.length_bound_mm, self.angle_bound_rad)
        params = seed_result.robot.parameters.ravel().copy()
        joint_noise = robot.joint_noise_scale(self.revolute_noise_rad, self.prismatic_noise_mm)
        problem = DeviationResiduals(robot, data, joint_noise if self.weighting == "joint_noise" else None)
        start = invert(umeyama(seed_result.robot.positions(q_reg), target))
        gauge = self._gauge(robot, problem, params, free)
        x = np.concatenate([params[free], start.translation, np.zeros(4)])
        n_eval = 0
        for _ in range(self.min_passes):
            problem.reweight(params)
            whiten = self._registration_whitening(robot, params, q_reg, joint_noise, start.scale)
            fun, jac = self._joint_problem(problem, robot, params, free, q_reg, target, start, whiten, gauge, initial)
            lo = np.concatenate([lower[free], np.full(7, -np.inf)])
            hi = np.concatenate([upper[free], np.full(7, np.inf)])
            sol = least_squares(
                fun, np.clip(x, lo, hi), jac=jac, bounds=(lo, hi), method="trf", x_scale="jac", **self.stop_options()
            )
            n_eval += int(sol.nfev)
            x = sol.x
            params[free] = x[: len(free)]
        to_base = similarity_of(x[len(free) :], start)
        model = robot.with_parameters(params)
        covariance = self._covariance(problem, robot, params, free, q_reg, target, start, whiten, gauge, initial, x)
        uncertainty = replace(seed_result.uncertainty, covariance=covariance) if seed_result.uncertainty else None
        history = [*seed_result.history, {"iteration": len(seed_result.history), "stage": "joint with registration"}]
        return CalibrationResult(
            robot=model,
            calibrated=seed_result.calibrated,
            excluded=seed_result.excluded,
            mean_deviation_before_mm=seed_result.mean_deviation_before_mm,
            mean_deviation_after_mm=float(
                np.mean(np.linalg.norm(data.centering_matrix() @ model.positions(data.q), axis=1))
            ),
            n_evaluations=seed_result.n_evaluations + n_eval,
            condition_number=seed_result.condition_number,
            history=history,
            uncertainty=uncertainty,
            registration=invert(to_base),
        )

    def _gauge(self, robot: DHRobot, problem: DeviationResiduals, params: np.ndarray, free: np.ndarray) -> np.ndarray:
        """The scale gauge over the free lengths (the similarity's scale carries the size)."""
        from sensorbot.calibration.fixed_point_lm import scale_gauge_row

        lengths = robot.length_mask() & np.isin(np.arange(len(params)), free)
        row = scale_gauge_row(robot, lengths) if self.scale_gauge == "auto" else None
        if row is None:
            return np.zeros((0, len(params)))
        problem.reweight(params)
        jac = problem.jacobian(params)
        typical = np.sqrt(np.mean(np.sum(jac[:, lengths] ** 2, axis=0)))
        return self.scale_gauge_weight * typical * row[None, :]

    def _registration_whitening(
        self, robot: DHRobot, params: np.ndarray, q: np.ndarray, joint_noise: np.ndarray, scale: float
    ) -> np.ndarray:
        """``Lᵀ`` per registration reading, ``L Lᵀ = (J_q Σ_q J_qᵀ + (s σ_t)² I)⁻¹`` (base frame)."""
        jq = robot.with_parameters(params).jacobian(q)[:, :3, :]
        cov = jq @ np.diag(joint_noise**2 / 3.0) @ jq.transpose(0, 2, 1)
        cov += (scale * self.target_noise_mm) ** 2 * np.eye(3)
        cov += 1e-6 * np.trace(cov, axis1=1, axis2=2).mean() * np.eye(3)
        return np.linalg.cholesky(np.linalg.inv(cov)).transpose(0, 2, 1)

    def _joint_problem(self, problem, robot, params, free, q_reg, target, start, whiten, gauge, initial):
        n_free = len(free)

        def split(x: np.ndarray) -> tuple[np.ndarray, Similarity]:
            p = params.copy()
            p[free] = x[:n_free]
            return p, similarity_of(x[n_free:], start)

        def registration_residuals(p: np.ndarray, to_base: Similarity) -> np.ndarray:
            return np.einsum("kab,kb->ka", whiten, robot.positions(q_reg, p) - to_base.apply(target)).ravel()

        def fun(x: np.ndarray) -> np.ndarray:
            p, to_base = split(x)
            return np.concatenate([problem.residuals(p), registration_residuals(p, to_base), gauge @ (p - initial)])

        def jac(x: np.ndarray) -> np.ndarray:
            p, to_base = split(x)
            j_fp = np.hstack([problem.jacobian(p)[:, free], np.zeros((problem.jacobian(p).shape[0], 7))])
            j_model = np.einsum("kab,kbl->kal", whiten, robot.parameter_jacobian(q_reg, p)[:, :, free])
            # The 7 similarity columns by central differences: seven cheap evaluations of 3·n residuals.
            j_sim = np.empty((3 * len(q_reg), 7))
            for i in range(7):
                step = np.zeros(7)
                step[i] = 1e-6
                plus = registration_residuals(p, similarity_of(x[n_free:] + step, start))
                minus = registration_residuals(p, similarity_of(x[n_free:] - step, start))
                j_sim[:, i] = (plus - minus) / 2e-6
            j_reg = np.hstack([j_model.reshape(-1, n_free), j_sim])
            j_gauge = np.hstack([gauge[:, free], np.zeros((len(gauge), 7))])
            return np.vstack([j_fp, j_reg, j_gauge])

        return fun, jac

    def _covariance(self, problem, robot, params, free, q_reg, target, start, whiten, gauge, initial, x) -> np.ndarray:
        """Parameter covariance (mm, rad) of the joint estimate under the assumed noise (sandwich)."""
        _, jac = self._joint_problem(problem, robot, params, free, q_reg, target, start, whiten, gauge, initial)
        j = jac(x)
        n_fp = problem.linear_map().shape[0]
        n_reg = 3 * len(q_reg)
        data_rows = j[: n_fp + n_reg]
        residual_map = problem.linear_map()
        joint_noise = robot.joint_noise_scale(self.revolute_noise_rad, self.prismatic_noise_mm)
        cov_fp = residual_map @ problem.position_covariance(params, joint_noise) @ residual_map.T
        jq = robot.with_parameters(params).jacobian(q_reg)[:, :3, :]
        tip = jq @ np.diag(joint_noise**2 / 3.0) @ jq.transpose(0, 2, 1) + (
            start.scale * self.target_noise_mm
        ) ** 2 * np.eye(3)
        blocks = whiten @ tip @ whiten.transpose(0, 2, 1)
        cov_reg = np.zeros((len(q_reg), 3, len(q_reg), 3))
        cov_reg[np.arange(len(q_reg)), :, np.arange(len(q_reg)), :] = blocks
        residual_cov = np.zeros((n_fp + n_reg, n_fp + n_reg))
        residual_cov[:n_fp, :n_fp] = cov_fp
        residual_cov[n_fp:, n_fp:] = cov_reg.reshape(n_reg, n_reg)
        hessian = j.T @ j
        gain = np.linalg.lstsq(hessian, data_rows.T, rcond=None)[0]
        full = gain @ residual_cov @ gain.T
        out = np.zeros((len(params), len(params)))
        out[np.ix_(free, free)] = full[: len(free), : len(free)]
        return out
