"""``fixed_point_nm``: the seed's fixed-point calibration technique, faithfully (§5.4.4).

High-level algorithm (§5.4.4.1, Figure 5.2):

1. convert the model and the joint data to metres and radians;
2. effective-parameter identification in *deep* mode (§5.4.4.2): perturb each parameter by
   1000 m or π/3 rad and keep it if the mean deviation changes; nudge null effective parameters
   (≈0 m, ≈k·2π rad) to non-null values and search again until the list stops growing;
3. parameter optimisation (§5.4.4.3): bounded Nelder–Mead on the mean deviation (Eq. 5.11–5.13)
   over the effective parameters, bounds ±2 cm / ±0.3 rad around the *initial* model, repeated
   from its own result while the mean deviation drops by more than 1 %;
4. identification again in *regular* mode on the optimised model;
5. back to 3 while the list changes, with the cycle rule (intersection of the lists since the
   repeated one);
6. convert back to millimetres.

Every threshold is a constructor parameter (a config value). Nelder–Mead is scipy's, with its
default initial simplex (5 % of each non-zero coordinate, 0.00025 for zeros, as MATLAB's
``fminsearch`` the seed used), on the metre-scaled parameters.
"""

from __future__ import annotations

import logging
import math
from typing import Annotated

import numpy as np
from scipy.optimize import minimize

from sensorbot.calibration.fixed_point import (
    CalibrationResult,
    Calibrator,
    EffectiveListHistory,
    FixedPointData,
    bounds_around,
    mean_deviation,
    scale_configurations,
    scale_lengths,
)
from sensorbot.calibration.identifiability import effective_parameters_by_perturbation, nudge_null_parameters
from sensorbot.kinematics.dh import DHRobot
from sensorbot.registry import CALIBRATION
from sensorbot.registry.declare import Doc, Ge, Gt, Lt, Unit, declared

log = logging.getLogger(__name__)

MM_PER_M = 1000.0


@CALIBRATION.register("fixed_point_nm")
@declared
class FixedPointNM(Calibrator):
    """The seed's technique: perturbation identification + bounded, repeated Nelder–Mead (§5.4.4)."""

    perturbation_length_m: Annotated[float, Gt(0), Unit("m"), Doc("perturbation of a length (§5.4.4.2)")] = 1000.0
    perturbation_angle_rad: Annotated[float, Gt(0), Unit("rad"), Doc("perturbation of an angle")] = math.pi / 3
    change_tolerance: Annotated[float, Ge(0), Doc("relative change of the mean deviation that counts")] = 1e-9
    change_floor_m: Annotated[float, Ge(0), Unit("m"), Doc("least change that counts (float rounding)")] = 1e-10
    null_length_m: Annotated[float, Ge(0), Unit("m"), Doc("a length this close to 0 is null (deep mode)")] = 1e-9
    null_angle_rad: Annotated[float, Ge(0), Unit("rad"), Doc("an angle this close to k·2π is null")] = 1e-9
    nudge_length_m: Annotated[float, Unit("m"), Doc("added to null effective lengths")] = 0.01
    nudge_angle_rad: Annotated[float, Unit("rad"), Doc("added to null effective angles")] = 0.1
    length_bound_m: Annotated[float, Gt(0), Unit("m"), Doc("half-width of the box around the initial lengths")] = 0.02
    angle_bound_rad: Annotated[float, Gt(0), Unit("rad"), Doc("half-width of the box around the initial angles")] = 0.3
    improvement_threshold: Annotated[
        float, Ge(0), Lt(1), Doc("repeat Nelder–Mead while the mean deviation drops by more than this fraction")
    ] = 0.01
    max_optimizations: Annotated[int, Ge(1), Doc("most Nelder–Mead runs per identification")] = 30
    max_identifications: Annotated[int, Ge(1), Doc("most identification rounds")] = 10
    max_deep_rounds: Annotated[int, Ge(0), Doc("most nudge-and-search rounds of deep identification")] = 10
    xatol: Annotated[float, Ge(0), Doc("Nelder–Mead parameter tolerance (m, rad)")] = 1e-10
    fatol: Annotated[float, Ge(0), Unit("m"), Doc("Nelder–Mead objective tolerance")] = 1e-13
    max_evaluations_per_parameter: Annotated[int, Ge(1), Doc("Nelder–Mead evaluations per effective parameter")] = 1000
    adaptive: Annotated[bool, Doc("Gao–Han adaptive coefficients (not the seed's)")] = False

    # ------------------------------------------------------------ §5.4.4.2
    def identify(self, robot: DHRobot, data: FixedPointData, deep: bool) -> np.ndarray:
        """Effective-parameter mask, regular or deep mode (robot and data in metres)."""
        everything = np.ones(4 * robot.n_links, dtype=bool)
        effective = effective_parameters_by_perturbation(
            robot,
            data,
            everything,
            self.perturbation_length_m,
            self.perturbation_angle_rad,
            self.change_tolerance,
            self.change_floor_m,
        )
        if not deep:
            return effective
        probe = robot
        for _ in range(self.max_deep_rounds):
            probe = nudge_null_parameters(
                probe, effective, self.null_length_m, self.null_angle_rad, self.nudge_length_m, self.nudge_angle_rad
            )
            found = effective_parameters_by_perturbation(
                probe,
                data,
                everything,
                self.perturbation_length_m,
                self.perturbation_angle_rad,
                self.change_tolerance,
                self.change_floor_m,
            )
            grown = effective | found
            if np.array_equal(grown, effective):
                break
            effective = grown
        return effective

    # ------------------------------------------------------------ §5.4.4.3
    def optimize(
        self, robot: DHRobot, data: FixedPointData, effective: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> tuple[np.ndarray, int, int]:
        """Repeated bounded Nelder–Mead over the effective parameters; returns params, #runs, #evals."""
        params = robot.parameters.ravel().copy()
        idx = np.flatnonzero(effective)
        if idx.size == 0:
            return params, 0, 0
        positions = robot.positions
        center = data.centering_matrix()
        q = data.q

        def objective(x: np.ndarray) -> float:
            p = params.copy()
            p[idx] = x
            return float(np.mean(np.linalg.norm(center @ positions(q, p), axis=1)))

        current = objective(params[idx])
        runs = evaluations = 0
        for _ in range(self.max_optimizations):
            res = minimize(
                objective,
                np.clip(params[idx], lower[idx], upper[idx]),
                method="Nelder-Mead",
                bounds=list(zip(lower[idx], upper[idx], strict=True)),
                options={
                    "xatol": self.xatol,
                    "fatol": self.fatol,
                    "maxfev": self.max_evaluations_per_parameter * idx.size,
                    "maxiter": self.max_evaluations_per_parameter * idx.size,
                    "adaptive": self.adaptive,
                },
            )
            runs += 1
            evaluations += int(res.nfev)
            if res.fun < current:
                params[idx] = res.x
            decrease = (current - res.fun) / current if current > 0 else 0.0
            current = min(current, float(res.fun))
            if decrease <= self.improvement_threshold:
                break
        return params, runs, evaluations

    # ------------------------------------------------------------ §5.4.4.1
    def calibrate(self, robot: DHRobot, data: FixedPointData) -> CalibrationResult:
        data.validate(robot)
        names = robot.parameter_names()
        before = mean_deviation(robot, data)
        model = scale_lengths(robot, 1.0 / MM_PER_M)
        data_m = FixedPointData(q=scale_configurations(robot, data.q, 1.0 / MM_PER_M), point=data.point)
        lower, upper = bounds_around(model, self.length_bound_m, self.angle_bound_rad)
        effective = self.identify(model, data_m, deep=True)
        lists = EffectiveListHistory([names[k] for k in np.flatnonzero(effective)])
        history: list[dict] = []
        evaluations = 0
        for iteration in range(self.max_identifications):
            params, runs, n = self.optimize(model, data_m, effective, lower, upper)
            evaluations += n
            model = model.with_parameters(params)
            history.append(
                {
                    "iteration": iteration,
                    "n_calibrated": int(effective.sum()),
                    "nelder_mead_runs": runs,
                    "evaluations": n,
                    "mean_deviation_mm": mean_deviation(model, data_m) * MM_PER_M,
                }
            )
            regular = self.identify(model, data_m, deep=False)
            nxt = lists.update([names[k] for k in np.flatnonzero(regular)])
            if nxt is None:
                break
            effective = np.array([name in nxt for name in names])
        result = scale_lengths(model, MM_PER_M)
        calibrated = [names[k] for k in np.flatnonzero(effective)]
        excluded = {
            name: "ineffective: perturbing it does not change the mean deviation (seed 5.4.4.2)"
            for k, name in enumerate(names)
            if not effective[k]
        }
        after = mean_deviation(result, data)
        log.info("fixed_point_nm: %d parameters, mean deviation %.4g -> %.4g mm", len(calibrated), before, after)
        return CalibrationResult(
            robot=result,
            calibrated=calibrated,
            excluded=excluded,
            mean_deviation_before_mm=before,
            mean_deviation_after_mm=after,
            n_evaluations=evaluations,
            history=history,
        )
