"""Experiment ``point_contact_demo``: the seed's point-contact demonstration, Tables 5.1–5.3 side by side.

Thirty configurations of the Bennett & Hollerbach robot touch the point that its loop-closing row
(Table 5.1, joint 0) defines; ``point_contact_bh`` calibrates a perturbed initial model from them.
The closed-loop error vanishes (Table 5.2) while the open-loop tip positions of the calibrated
model differ from the true ones (Table 5.3), because d₁, θ₁ and the loop row's d₀, a₀ are not
identifiable (seed §5.3.4.1). The seed's own calibrated values (Table 5.1) are checked against its
Table 5.3 on its two printed configurations.
"""

from __future__ import annotations

from typing import Annotated, ClassVar

import numpy as np

from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.calibration.point_contact_bh import LOOP_KEYS, PointContactBH, closed_loop_robot
from sensorbot.calibration.simulation import configurations_reaching
from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.kinematics.dh import Link, link_transforms
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, Ge, Unit, declared

# Seed §5.3.4.1: the two printed configurations (rad) and Tables 5.1 (calibrated, m) and 5.3 (m).
SEED_CONFIGURATIONS = [
    [0.7019, 1.1987, -1.5348, -1.0081, -1.1480, -0.6245],
    [1.3863, 0.0161, 0.2820, 0.2294, -1.9752, -0.8118],
]
SEED_CALIBRATED = {"joint0.d": 1.5512, "joint0.a": 0.7547, "joint1.d": 1.6836, "joint1.theta": 0.1454}
SEED_TABLE_5_3 = {"true": [-0.7370, 0.7054, 1.4294], "calibrated": [-0.7547, 0.6864, 1.3910]}


@EXPERIMENT.register("point_contact_demo")
@declared
class PointContactDemo(Experiment):
    """Reproduce seed Tables 5.1–5.3 with ``point_contact_bh`` (mm and rad)."""

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "calibration": "calibration",
    }

    loop_closing: dict[str, float] | None = None
    n_configurations: Annotated[int, Ge(1)] = 30
    initial_length_error_mm: Annotated[
        float, Ge(0), Unit("mm"), Doc("the initial model's lengths are off by up to this")
    ] = 30.0
    initial_angle_error_rad: Annotated[
        float, Ge(0), Unit("rad"), Doc("the initial model's angles are off by up to this")
    ] = 0.03
    min_separation_mm: Annotated[float, Ge(0), Unit("mm")] = 10.0

    def check_relations(self) -> None:
        if sorted(self.loop) != sorted(LOOP_KEYS):
            raise ValueError("loop_closing: needs exactly alpha, a, theta, d (mm, rad)")

    @property
    def loop(self) -> dict[str, float]:
        """The loop-closing link (mm, rad); the seed's when ``loop_closing`` is null."""
        return self.loop_closing or {"alpha": 3.6, "a": 737.0, "theta": 0.0, "d": 1594.0}

    def run(self, ctx: RunContext) -> dict[str, float]:
        true = ctx.build("robot_model", "robot").robot
        calibrator = ctx.build("calibration")
        if not isinstance(calibrator, PointContactBH):
            raise ConfigError("calibration: point_contact_demo needs calibration=point_contact_bh")
        loop = Link("fixed", *(float(self.loop[k]) for k in LOOP_KEYS))
        closed_true = closed_loop_robot(true, loop)
        point = np.linalg.inv(link_transforms("standard", *loop.parameters))[:3, 3]
        rng = ctx.rng(0)
        q = configurations_reaching(true, point, self.n_configurations, rng, self.min_separation_mm, attempts=2000)
        if q is None:
            chosen = ctx.choices.get("robot", "?")
            hint = (
                f"; the loop-closing row task.loop_closing belongs to the seed's point-contact robot: set "
                f"robot=point_contact_robot (robot={chosen} was chosen), or give a task.loop_closing its arm reaches"
                if chosen != "point_contact_robot"
                else "; lower task.n_configurations or task.min_separation_mm"
            )
            raise ConfigError(
                f"task: fewer than {self.n_configurations} configurations reach the contact point "
                f"{np.round(point, 1).tolist()} mm{hint}"
            )
        data = FixedPointData(q=q, point=np.zeros(len(q), dtype=int))

        # Initial model: every calibrated parameter (robot and loop row) off by a uniform error.
        names = closed_true.parameter_names()
        free = np.array([n not in calibrator.held for n in names])
        lengths = closed_true.length_mask()
        half = np.where(lengths, self.initial_length_error_mm, self.initial_angle_error_rad)
        start = closed_true.parameters.ravel() + free * rng.uniform(-1, 1, len(names)) * half
        start_closed = closed_true.with_parameters(start)
        calibrator.loop_closing = dict(zip(LOOP_KEYS, map(float, start_closed.links[0].parameters), strict=True))
        initial = true.with_parameters(start_closed.parameters[1:])
        result = calibrator.calibrate(initial, data)
        cal_loop = Link("fixed", *(calibrator.loop_closing_calibrated[k] for k in LOOP_KEYS))
        closed_cal = closed_loop_robot(result.robot, cal_loop)

        closed_true_err = np.linalg.norm(closed_true.positions(q), axis=1)
        closed_cal_err = np.linalg.norm(closed_cal.positions(q), axis=1)
        open_gap = np.linalg.norm(result.robot.positions(q) - true.positions(q), axis=1)
        p_true, p_cal = closed_true.parameters.ravel(), closed_cal.parameters.ravel()
        diff = dict(zip(names, p_cal - p_true, strict=True))
        others = [abs(v) for n, v in diff.items() if n not in ("joint0.d", "joint0.a", "joint1.d", "joint1.theta")]

        # The seed's own calibrated model on its printed configurations (Table 5.3).
        seed_q = np.array(SEED_CONFIGURATIONS)
        seed_params = p_true.copy()
        for n, v in SEED_CALIBRATED.items():
            seed_params[names.index(n)] = v * (1000.0 if lengths[names.index(n)] else 1.0)
        seed_cal = closed_true.with_parameters(seed_params)
        seed_open_true = true.positions(seed_q) / 1000.0
        seed_open_cal = _open_loop(seed_cal, seed_q) / 1000.0

        metrics = {
            "closed_loop_mean_error_true_mm": float(closed_true_err.mean()),
            "closed_loop_mean_error_calibrated_mm": float(closed_cal_err.mean()),
            "open_loop_mean_discrepancy_mm": float(open_gap.mean()),
            "d1_error_mm": float(diff["joint1.d"]),
            "theta1_error_rad": float(diff["joint1.theta"]),
            "d0_error_mm": float(diff["joint0.d"]),
            "a0_error_mm": float(diff["joint0.a"]),
            "max_other_parameter_error": float(max(others)),
            "seed_table_5_3_true_max_error_mm": float(np.abs(seed_open_true - SEED_TABLE_5_3["true"]).max() * 1000),
            "seed_table_5_3_calibrated_max_error_mm": float(
                np.abs(seed_open_cal - SEED_TABLE_5_3["calibrated"]).max() * 1000
            ),
        }
        ctx.log_text(_table_5_1(names, closed_true, start_closed, closed_cal, calibrator.held), "table_5_1.tsv")
        ctx.log_text(
            _positions_table(q[:2], closed_true.positions(q[:2]), closed_cal.positions(q[:2]), "closed"),
            "table_5_2.tsv",
        )
        ctx.log_text(
            _positions_table(q[:2], true.positions(q[:2]), result.robot.positions(q[:2]), "open")
            + "\n# seed (Table 5.3, m): true "
            + str(SEED_TABLE_5_3["true"])
            + ", calibrated "
            + str(SEED_TABLE_5_3["calibrated"])
            + "; from the seed's Table 5.1 values on its printed configurations: true "
            + str(np.round(seed_open_true, 4).tolist())
            + f", calibrated {np.round(seed_open_cal, 4).tolist()}\n",
            "table_5_3.tsv",
        )
        ctx.log_json(result.summary(), "calibration.json")
        return metrics


def _open_loop(closed, q: np.ndarray) -> np.ndarray:
    """Tip positions without the loop row (the robot alone), mm."""
    from dataclasses import replace

    return replace(closed, links=closed.links[1:], first_index=1).positions(q)


def _table_5_1(names, true, initial, calibrated, excluded) -> str:
    lines = ["parameter\ttrue\tinitial\tcalibrated\tnote"]
    for n, t, i, c in zip(
        names, true.parameters.ravel(), initial.parameters.ravel(), calibrated.parameters.ravel(), strict=True
    ):
        note = "*excluded" if n in excluded else ("differs" if abs(c - t) > 1e-6 else "")
        lines.append(f"{n}\t{t:.4f}\t{i:.4f}\t{c:.4f}\t{note}")
    return "\n".join(lines) + "\n"


def _positions_table(q, p_true, p_cal, kind: str) -> str:
    lines = [f"configuration_rad\t{kind}_loop_true_mm\t{kind}_loop_calibrated_mm"]
    for qi, a, b in zip(q, p_true, p_cal, strict=True):
        lines.append(f"{np.round(qi, 4).tolist()}\t{np.round(a, 4).tolist()}\t{np.round(b, 4).tolist()}")
    return "\n".join(lines) + "\n"
