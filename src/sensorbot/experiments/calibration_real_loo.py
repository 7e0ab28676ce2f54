"""Experiment ``calibration_real_loo``: leave-one-fixed-point-out calibration of recorded data (§5.6.5).

For each fixed point, the model is calibrated on the configurations of all the other points and
evaluated on the left-out one: the mean deviation of its tips from their estimated point (Eq. 5.9–
5.11), for the initial and the calibrated model. Reports the per-point values (Figures 5.6/5.8) and
their averages (Tables 5.30/5.31) and plots the tip scatter of one point before and after (Figure
5.7). No registration is done, as in the seed. The data format is in
:mod:`sensorbot.calibration.joint_data`.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated, ClassVar

import numpy as np

from sensorbot.calibration.fixed_point import deviations, mean_deviation
from sensorbot.calibration.joint_data import read_fixed_point_csv
from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.simulated_calibration import describe
from sensorbot.kinematics.robot_model import robot_to_yaml
from sensorbot.registry import EXPERIMENT, INPUT_PATH, ConfigError
from sensorbot.registry.declare import Doc, declared

EXAMPLE = "microscribe_g2x_fixed_points.csv"


def resolve_data(path: str | None) -> Path:
    """A user path, or the packaged example (``sensorbot/data/calibration/``)."""
    if path:
        return Path(path).expanduser()
    return Path(str(resources.files("sensorbot") / "data" / "calibration" / EXAMPLE))


@EXPERIMENT.register("calibration_real_loo")
@declared
class CalibrationRealLOO(Experiment):
    """Leave-one-fixed-point-out calibration of recorded joint configurations (seed §5.6.5)."""

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "calibration": "calibration",
    }

    data_path: INPUT_PATH | None = None
    scatter_point: Annotated[str | None, Doc("fixed point of the tip scatter plot (Figure 5.7); null: the last")] = None

    def run(self, ctx: RunContext) -> dict[str, float]:
        initial = ctx.build("robot_model", "robot").robot
        calibrator = ctx.build("calibration")
        path = resolve_data(self.data_path)
        try:
            data = read_fixed_point_csv(path, initial)
        except ValueError as exc:
            raise ConfigError(f"{describe(ctx, 'task')}.data_path: {exc}") from exc
        points = list(data.point_ids)
        if len(points) < 3:
            raise ConfigError(
                f"{describe(ctx, 'task')}.data_path: {path} has {len(points)} fixed points; leave-one-out needs ≥ 3"
            )
        try:
            for left in points:
                data.subset(data.point != left).validate(initial, f"{path} without point {left}")
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc

        rows = []
        metrics: dict[str, float] = {}
        models = {}
        for left in points:
            train, test = data.subset(data.point != left), data.subset(data.point == left)
            result = calibrator.calibrate(initial, train)
            models[left] = result.robot
            before, after = mean_deviation(initial, test), mean_deviation(result.robot, test)
            rows.append((left, before, after, len(result.calibrated)))
            metrics[f"point_{left}_initial_mean_deviation_mm"] = before
            metrics[f"point_{left}_calibrated_mean_deviation_mm"] = after
            ctx.log_text(
                robot_to_yaml(result.robot, f"{initial.name} calibrated without point {left}"),
                f"models/without_{left}.yaml",
            )
        metrics["initial_average_mean_deviation_mm"] = float(np.mean([r[1] for r in rows]))
        metrics["calibrated_average_mean_deviation_mm"] = float(np.mean([r[2] for r in rows]))
        metrics["average_reduction_fraction"] = (
            1.0 - metrics["calibrated_average_mean_deviation_mm"] / metrics["initial_average_mean_deviation_mm"]
        )
        table = ["left_out_point\tinitial_mean_deviation_mm\tcalibrated_mean_deviation_mm\tn_calibrated_parameters"]
        table += [f"{p}\t{b:.4f}\t{a:.4f}\t{n}" for p, b, a, n in rows]
        table.append(
            f"average\t{metrics['initial_average_mean_deviation_mm']:.4f}\t{metrics['calibrated_average_mean_deviation_mm']:.4f}\t"
        )
        ctx.log_text("\n".join(table) + "\n", "leave_one_out.tsv")
        self._plots(ctx, rows, data, initial, models)
        return metrics

    def _plots(self, ctx: RunContext, rows, data, initial, models) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        labels = [str(r[0]) for r in rows]
        x = np.arange(len(rows))
        fig, ax = plt.subplots(figsize=(7.5, 3.5), layout="constrained")
        ax.bar(x - 0.2, [r[1] for r in rows], 0.4, label="initial model")
        ax.bar(x + 0.2, [r[2] for r in rows], 0.4, label="calibrated without the point")
        ax.set_xticks(x, labels)
        ax.set_xlabel("left-out fixed point")
        ax.set_ylabel("mean deviation (mm)")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        ctx.log_figure(fig, "mean_deviation_per_point.png")  # seed Figures 5.6 / 5.8
        plt.close(fig)

        point = self.scatter_point if self.scatter_point in models else labels[-1]
        test = data.subset(data.point == point)
        fig = plt.figure(figsize=(5, 5))
        ax3 = fig.add_subplot(projection="3d")
        for model, label in ((initial, "initial"), (models[point], "calibrated")):
            d = deviations(model, test)
            ax3.scatter(d[:, 0], d[:, 1], d[:, 2], label=label, s=12)
        ax3.set_xlabel("x (mm)")
        ax3.set_ylabel("y (mm)")
        ax3.set_zlabel("z (mm)")
        ax3.set_title(f"tips around the estimated fixed point {point}")
        ax3.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        ctx.log_figure(fig, "tip_scatter.png")  # seed Figure 5.7
        plt.close(fig)
