"""``point_contact_bh``: Bennett & Hollerbach's point-contact calibration, as the seed reran it (§5.3.4.1).

A loop-closing transformation — one extra DH row (row 0) from the robot's base to a frame at the
fixed point — makes the contact point the origin, so the closed-loop tip position must be (0, 0, 0)
for every configuration and open-loop least squares applies (Levenberg–Marquardt, MINPACK). One
length is taken as known (``joint2.d`` of their robot), and the final twist and the loop row's
α and θ are excluded, as marked with asterisks in seed Table 5.1. The seed's finding, which this
reproduces, is that the closed-loop error goes to zero while d₁ and θ₁ (with d₀, a₀ of the loop
row) take wrong values: a uniform shift or spin of the base is absorbed by the loop row, so the
open-loop tip positions are wrong (Tables 5.2 and 5.3).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated

import numpy as np
from scipy.optimize import least_squares

from sensorbot.calibration.fixed_point import CalibrationResult, Calibrator, FixedPointData, mean_deviation
from sensorbot.calibration.fixed_point_lm import LeastSquaresStop, MaxEvaluations
from sensorbot.kinematics.dh import DHRobot, Link
from sensorbot.registry import CALIBRATION
from sensorbot.registry.declare import Doc, declared

LOOP_KEYS = ("alpha", "a", "theta", "d")
# Seed Table 5.1: the initial loop row (mm, rad) and the parameters marked with asterisks.
SEED_LOOP_ROW = {"alpha": 3.6, "a": 737.0, "theta": 0.0, "d": 1594.0}
SEED_EXCLUDED = ("joint0.alpha", "joint0.theta", "joint2.d", "joint6.alpha")


def closed_loop_robot(robot: DHRobot, loop: Link) -> DHRobot:
    """The robot with the loop-closing row prepended as row 0 (a fixed joint, θ_var = 0)."""
    return replace(robot, links=(loop, *robot.links), first_index=0)


@CALIBRATION.register("point_contact_bh")
@declared
class PointContactBH(LeastSquaresStop, Calibrator):
    """Point-contact calibration with a loop-closing row and one known length (Bennett & Hollerbach).

    ``loop_closing`` is the initial loop row (mm, rad); ``excluded`` names parameters held at their
    initial values (row 0 is the loop row); when not given, both are seed Table 5.1's (``loop_row``
    and ``held`` are the values in use). After ``calibrate``, ``loop_closing_calibrated`` holds the
    fitted loop row (``None`` before).
    """

    loop_closing: Annotated[
        dict[str, float] | None, Doc("initial loop row {alpha, a, theta, d} (mm, rad); default seed Table 5.1")
    ] = None
    excluded: Annotated[list[str] | None, Doc("parameters held at their initial values; default Table 5.1's")] = None
    max_nfev: MaxEvaluations = 20000

    loop_closing_calibrated = None  # set by calibrate

    @property
    def loop_row(self) -> dict[str, float]:
        """The initial loop row: ``loop_closing``, or the seed's when not given."""
        return self.loop_closing or dict(SEED_LOOP_ROW)

    @property
    def held(self) -> list[str]:
        """The parameters held at their initial values: ``excluded``, or the seed's when not given."""
        return self.excluded if self.excluded is not None else list(SEED_EXCLUDED)

    def check_relations(self) -> None:
        missing = [k for k in LOOP_KEYS if k not in self.loop_row]
        extra = sorted(set(self.loop_row) - set(LOOP_KEYS))
        if missing or extra:
            raise ValueError(
                f"loop_closing: needs exactly alpha, a, theta, d (mm, rad); missing {missing}, unknown {extra}"
            )

    def calibrate(self, robot: DHRobot, data: FixedPointData) -> CalibrationResult:
        if len(data.point_ids) != 1:
            raise ValueError(
                "point_contact_bh uses one contact point (the loop row closes on it); "
                f"got {len(data.point_ids)} fixed points"
            )
        data.validate(robot)
        loop = Link("fixed", *(float(self.loop_row[k]) for k in LOOP_KEYS))
        closed = closed_loop_robot(robot, loop)
        names = closed.parameter_names()
        unknown = sorted(set(self.held) - set(names))
        if unknown:
            raise ValueError(
                f"excluded: {unknown[0]!r} is not a parameter of the closed loop ({names[0]} … {names[-1]})"
            )
        free = np.array([n not in self.held for n in names])
        idx = np.flatnonzero(free)
        params = closed.parameters.ravel().copy()

        def fun(x: np.ndarray) -> np.ndarray:
            p = params.copy()
            p[idx] = x
            return closed.positions(data.q, p).ravel()

        def jac(x: np.ndarray) -> np.ndarray:
            p = params.copy()
            p[idx] = x
            return closed.parameter_jacobian(data.q, p)[:, :, idx].reshape(-1, idx.size)

        before_closed = float(np.mean(np.linalg.norm(closed.positions(data.q), axis=1)))
        sol = least_squares(
            fun,
            params[idx],
            jac=jac,
            method="lm",
            **self.stop_options(),
        )
        params[idx] = sol.x
        fitted = closed.with_parameters(params)
        after_closed = float(np.mean(np.linalg.norm(fitted.positions(data.q), axis=1)))
        self.loop_closing_calibrated = dict(zip(LOOP_KEYS, map(float, fitted.links[0].parameters), strict=True))
        calibrated_robot = replace(fitted, links=fitted.links[1:], first_index=robot.first_index)
        return CalibrationResult(
            robot=calibrated_robot,
            calibrated=[names[k] for k in idx],
            excluded={n: "excluded (known or unidentifiable, seed Table 5.1 asterisk)" for n in self.held},
            mean_deviation_before_mm=mean_deviation(robot, data),
            mean_deviation_after_mm=mean_deviation(calibrated_robot, data),
            n_evaluations=int(sol.nfev),
            history=[
                {
                    "closed_loop_mean_error_before_mm": before_closed,
                    "closed_loop_mean_error_after_mm": after_closed,
                    "loop_closing_calibrated": self.loop_closing_calibrated,
                    "solver_status": int(sol.status),
                }
            ],
        )
