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

import numpy as np
from scipy.optimize import least_squares

from sensorbot.calibration.fixed_point import CalibrationResult, Calibrator, FixedPointData, mean_deviation
from sensorbot.kinematics.dh import DHRobot, Link
from sensorbot.registry import CALIBRATION

LOOP_KEYS = ("alpha", "a", "theta", "d")


def closed_loop_robot(robot: DHRobot, loop: Link) -> DHRobot:
    """The robot with the loop-closing row prepended as row 0 (a fixed joint, θ_var = 0)."""
    return replace(robot, links=(loop, *robot.links), first_index=0)


@CALIBRATION.register("point_contact_bh")
class PointContactBH(Calibrator):
    """Point-contact calibration with a loop-closing row and one known length (Bennett & Hollerbach).

    ``loop_closing`` is the initial loop row (mm, rad); ``excluded`` names parameters held at their
    initial values (row 0 is the loop row). After ``calibrate``, ``loop_closing_calibrated`` holds
    the fitted loop row.
    """

    def __init__(
        self,
        loop_closing: dict[str, float] | None = None,
        excluded: list[str] | None = None,
        ftol: float = 1e-15,
        xtol: float = 1e-15,
        gtol: float = 1e-15,
        max_nfev: int = 20000,
    ) -> None:
        loop_closing = loop_closing or {"alpha": 3.6, "a": 737.0, "theta": 0.0, "d": 1594.0}
        missing = [k for k in LOOP_KEYS if k not in loop_closing]
        extra = sorted(set(loop_closing) - set(LOOP_KEYS))
        if missing or extra:
            raise ValueError(
                f"loop_closing: needs exactly alpha, a, theta, d (mm, rad); missing {missing}, unknown {extra}"
            )
        self.loop_closing = loop_closing
        self.excluded = (
            excluded if excluded is not None else ["joint0.alpha", "joint0.theta", "joint2.d", "joint6.alpha"]
        )
        self.ftol = ftol
        self.xtol = xtol
        self.gtol = gtol
        self.max_nfev = max_nfev
        self.loop_closing_calibrated: dict[str, float] | None = None

    def calibrate(self, robot: DHRobot, data: FixedPointData) -> CalibrationResult:
        if len(data.point_ids) != 1:
            raise ValueError(
                "point_contact_bh uses one contact point (the loop row closes on it); "
                f"got {len(data.point_ids)} fixed points"
            )
        data.validate(robot)
        loop = Link("fixed", *(float(self.loop_closing[k]) for k in LOOP_KEYS))
        closed = closed_loop_robot(robot, loop)
        names = closed.parameter_names()
        unknown = sorted(set(self.excluded) - set(names))
        if unknown:
            raise ValueError(
                f"excluded: {unknown[0]!r} is not a parameter of the closed loop ({names[0]} … {names[-1]})"
            )
        free = np.array([n not in self.excluded for n in names])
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
            ftol=self.ftol,
            xtol=self.xtol,
            gtol=self.gtol,
            max_nfev=self.max_nfev,
        )
        params[idx] = sol.x
        fitted = closed.with_parameters(params)
        after_closed = float(np.mean(np.linalg.norm(fitted.positions(data.q), axis=1)))
        self.loop_closing_calibrated = dict(zip(LOOP_KEYS, map(float, fitted.links[0].parameters), strict=True))
        calibrated_robot = replace(fitted, links=fitted.links[1:], first_index=robot.first_index)
        return CalibrationResult(
            robot=calibrated_robot,
            calibrated=[names[k] for k in idx],
            excluded={n: "excluded (known or unidentifiable, seed Table 5.1 asterisk)" for n in self.excluded},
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
