"""The seed's ideal and noisy simulation experiments (§5.6.3–5.6.4), shared by both experiments.

Protocol: fixed points and configurations per point from Table 5.5 (by robot), found by inverse
kinematics on the true model; seven random registration configurations; uniform joint noise on the
calibration and registration readings (noisy experiment only); calibration of the perturbed model;
registration of the calibrated model with the registration points; evaluation on 1,000 random
noise-free configurations (Eq. 5.19–5.20, means with 95 % confidence intervals). The *floor* is the
true model registered with the same noisy registration points and evaluated the same way: what a
perfect calibration would score under this protocol. Beside them: the *intrinsic* error (the
calibrated model after the best similarity to the true one over the evaluation configurations, i.e.
with a perfect registration) and, for variants that linearise, the intrinsic error their parameter
covariance predicts (:mod:`sensorbot.calibration.uncertainty`), the estimator's bound.
"""

from __future__ import annotations

import logging
import time
from typing import Annotated, Any, ClassVar

import numpy as np

from sensorbot.calibration.evaluation import pose_errors
from sensorbot.calibration.fixed_point import CalibrationResult, FixedPointData
from sensorbot.calibration.registration import (
    RegistrationReadings,
    Similarity,
    check_registration_points,
    registered_robot,
)
from sensorbot.calibration.simulation import add_joint_noise, fixed_point_protocol
from sensorbot.calibration.uncertainty import (
    CalibrationUncertainty,
    configurations_per_point_for,
    intrinsic_model_error,
    predicted_model_error,
)
from sensorbot.experiments.base import RunContext
from sensorbot.kinematics.dh import PARAMETER_FIELDS, DHRobot
from sensorbot.kinematics.robot_model import robot_to_yaml
from sensorbot.merit import ratio
from sensorbot.registry import ConfigError
from sensorbot.registry.checks import check_points_mm
from sensorbot.registry.declare import Doc, Ge, Gt, Lt, Unit, declared

log = logging.getLogger(__name__)

# Fixed-point data are tip positions. Rotating the tool about its tip moves no tip, and the last DH row's four
# parameters always leave such a rotation free (three position equations, four unknowns, the same for every
# configuration), so no fixed-point calibration determines the tool's orientation.
# A floor below this is float rounding in forward kinematics of metre-scale arms (~1e-10 mm), not an error.
FLOOR_RESOLUTION_MM = 1e-6

# Seed Table 5.5: fixed points × configurations per point.
SEED_PROTOCOLS: dict[str, dict[str, int]] = {
    "aesop1000": {"fixed_points": 5, "configurations_per_point": 15},
    "microscribe_g2x": {"fixed_points": 5, "configurations_per_point": 15},
    "puma560": {"fixed_points": 8, "configurations_per_point": 4},
    "stanford_arm": {"fixed_points": 6, "configurations_per_point": 12},
}


def check_same_structure(true_robot: DHRobot, initial: DHRobot, where: str) -> None:
    if (true_robot.convention, true_robot.joint_types, true_robot.n_links) != (
        initial.convention,
        initial.joint_types,
        initial.n_links,
    ):
        raise ConfigError(
            f"{where}: the initial model ({initial.name}: {initial.convention}, {initial.n_links} rows, joints "
            f"{initial.joint_types}) does not have the structure of the true model ({true_robot.name}: "
            f"{true_robot.convention}, {true_robot.n_links} rows, joints {true_robot.joint_types})"
        )


def dh_table(models: dict[str, DHRobot]) -> str:
    """Tab-separated DH tables side by side (the layout of seed Tables 5.6–5.27), mm and rad."""
    header = ["row", "type"] + [f"{label}.{f}" for label in models for f in PARAMETER_FIELDS]
    first = next(iter(models.values()))
    lines = ["\t".join(header)]
    for i, link in enumerate(first.links):
        cells = [str(i + first.first_index), link.joint_type]
        for model in models.values():
            cells += [f"{v:.6f}" for v in model.links[i].parameters]
        lines.append("\t".join(cells))
    return "\n".join(lines) + "\n"


def log_calibration_artifacts(ctx: RunContext, result: CalibrationResult, initial: DHRobot, extra: dict) -> None:
    """Calibrated model (a robot YAML), the effective-parameter list and the DH table."""
    label = f"{initial.name} calibrated ({ctx.choices.get('calibration', 'calibration')})"
    ctx.log_text(robot_to_yaml(result.robot, label), "calibrated_robot.yaml")
    ctx.log_json({**result.summary(), **extra}, "calibration.json")


def error_histogram(
    ctx: RunContext,
    series: dict[str, np.ndarray],
    name: str,
    unit: str,
    quantity: str,
    reference: tuple[str, float] | None = None,
) -> None:
    """Histograms of per-configuration errors on shared bins; ``reference`` (e.g. the floor's mean, often
    orders of magnitude below the others and invisible as a histogram) is drawn as a labelled line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    bins = np.histogram_bin_edges(np.concatenate(list(series.values())), bins=40)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for color, (label, values) in zip(colors, series.items(), strict=False):
        ax.hist(values, bins=bins, alpha=0.6, color=color, label=f"{label} (mean {np.mean(values):.3g} {unit})")
    if reference is not None:
        ax.axvline(
            reference[1], color="black", linestyle="--", label=f"{reference[0]} (mean {reference[1]:.3g} {unit})"
        )
    ax.set_xlabel(f"{quantity} ({unit})")
    ax.set_ylabel("configurations (count)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ctx.log_figure(fig, name)
    plt.close(fig)


@declared
class SimulatedCalibration:
    """Ideal (no noise) or noisy simulation of fixed-point calibration and registration.

    The registered experiments (``calibration_ideal``, ``calibration_noisy``) combine this with
    :class:`sensorbot.experiments.base.Experiment` and give the joint noise (``revolute_noise_rad``,
    ``prismatic_noise_mm``: half-widths of the uniform noise) and ``target_intrinsic_error_mm``.
    """

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "initial_robot": "robot_model",
        "calibration": "calibration",
        "registration": "registration",
    }

    protocols: Annotated[
        dict[str, dict[str, int]] | None, Doc("per robot label: {fixed_points: n, configurations_per_point: m}")
    ] = None
    fixed_points: Annotated[int, Ge(1), Doc("fixed points; default: seed Table 5.5 for the robot")] | None = None
    configurations_per_point: Annotated[int, Ge(1), Doc("default: seed Table 5.5 for the robot")] | None = None
    fixed_points_mm: Annotated[
        list[list[float]] | None, Doc("[[x, y, z], ...] in the true base frame, mm; overrides fixed_points")
    ] = None
    n_registration_points: Annotated[int, Ge(3), Doc("random configurations the registration touches")] = 7
    n_evaluation_configurations: Annotated[int, Ge(2), Doc("noise-free configurations evaluated")] = 1000
    min_separation_mm: Annotated[float, Ge(0), Unit("mm"), Doc("least distance between fixed points")] = 10.0
    confidence: Annotated[float, Gt(0), Lt(1), Doc("level of the confidence intervals")] = 0.95

    def check_relations(self) -> None:
        check_points_mm("fixed_points_mm", self.fixed_points_mm)

    def protocol(self, robot_choice: str | None) -> tuple[int, int]:
        table = {**SEED_PROTOCOLS, **(self.protocols or {})}
        entry = table.get(robot_choice or "", {})
        points = self.fixed_points or entry.get("fixed_points")
        per_point = self.configurations_per_point or entry.get("configurations_per_point")
        if self.fixed_points_mm is not None:
            points = len(self.fixed_points_mm)
        if not points or not per_point:
            raise ConfigError(
                f"task: no protocol for robot {robot_choice!r}; give task.fixed_points and "
                f"task.configurations_per_point (seed Table 5.5 covers {', '.join(SEED_PROTOCOLS)})"
            )
        return int(points), int(per_point)

    def bound_metrics(
        self, true_robot: DHRobot, result: CalibrationResult, q_eval: np.ndarray, per_point: int
    ) -> dict[str, float]:
        """Measured intrinsic error beside the one the linearised covariance predicts (mm).

        Intrinsic: the calibrated model against the true one after the best similarity over the
        evaluation configurations, i.e. what remains with a perfect registration. With
        ``target_intrinsic_error_mm`` also the configurations per fixed point the prediction says
        that target needs.
        """
        out = {"intrinsic_mean_position_error_mm": intrinsic_model_error(true_robot, result.robot, q_eval)}
        if result.uncertainty is None:
            return out
        predicted = predicted_model_error(result.robot, q_eval, result.uncertainty.covariance)
        out["predicted_intrinsic_position_error_mm"] = predicted
        out["intrinsic_to_predicted_ratio"] = out["intrinsic_mean_position_error_mm"] / predicted
        out["noise_variance_factor"] = result.uncertainty.variance_factor
        # The same prediction with the noise the residuals show (none on ideal data) instead of the assumed one.
        out["predicted_intrinsic_position_error_observed_noise_mm"] = predicted * np.sqrt(
            result.uncertainty.variance_factor
        )
        out.update(frame_determination_counts(result.uncertainty))
        out["n_parameters_not_determined"] = float(
            sum(v == "not determined" for v in result.uncertainty.parameter_status().values())
        )
        if self.target_intrinsic_error_mm is not None:
            out["configurations_per_point_for_target"] = float(
                configurations_per_point_for(self.target_intrinsic_error_mm, predicted, per_point)
            )
        return out

    def run(self, ctx: RunContext) -> dict[str, float]:
        true_robot = ctx.build("robot_model", "robot").robot
        initial = ctx.build("robot_model", "initial_robot").robot
        check_same_structure(true_robot, initial, describe(ctx, "initial_robot"))
        calibrator = ctx.build("calibration")
        registration = ctx.build("registration")
        n_points, per_point = self.protocol(ctx.choices.get("robot"))
        n_configurations = n_points * per_point
        if 3 * n_configurations < 4 * true_robot.n_links:
            raise ConfigError(
                f"{describe(ctx, 'task')}: too few configurations for the unknowns: 3·{n_configurations} < "
                f"4·{true_robot.n_links} (seed Eq. 5.8: 3·n_configurations ≥ 4·n_joints)"
            )
        geometry, reg_rng, eval_rng, noise_rng = ctx.rng(0), ctx.rng(1), ctx.rng(2), ctx.rng(3)
        try:
            points, clean = fixed_point_protocol(
                true_robot,
                geometry,
                n_points,
                per_point,
                points_mm=None if self.fixed_points_mm is None else np.array(self.fixed_points_mm),
                min_separation_mm=self.min_separation_mm,
            )
        except ValueError as exc:
            raise ConfigError(f"{describe(ctx, 'task')}: {exc}") from exc
        q_reg = true_robot.random_configurations(reg_rng, self.n_registration_points)
        q_eval = true_robot.random_configurations(eval_rng, self.n_evaluation_configurations)
        target = true_robot.positions(q_reg)
        check_registration_points(target, target)
        data = FixedPointData(
            q=add_joint_noise(true_robot, clean.q, noise_rng, self.revolute_noise_rad, self.prismatic_noise_mm),
            point=clean.point,
        )
        q_reg_read = add_joint_noise(true_robot, q_reg, noise_rng, self.revolute_noise_rad, self.prismatic_noise_mm)

        start = time.perf_counter()
        if getattr(calibrator, "uses_registration", False):
            result = calibrator.calibrate(initial, data, RegistrationReadings(q_reg_read, target))
        else:
            result = calibrator.calibrate(initial, data)
        seconds = time.perf_counter() - start
        reg = result.registration or registration.register(result.robot.positions(q_reg_read), target)
        floor_reg = registration.register(true_robot.positions(q_reg_read), target)

        before = pose_errors(true_robot, initial, q_eval, None)
        after = pose_errors(true_robot, result.robot, q_eval, reg)
        floor = pose_errors(true_robot, true_robot, q_eval, floor_reg)
        metrics: dict[str, float] = {}
        metrics.update(after.summary("", self.confidence))
        metrics.update(before.summary("initial_", self.confidence))
        metrics.update(floor.summary("floor_", self.confidence))
        metrics["position_error_ratio_to_floor"] = ratio(
            metrics["mean_position_error_mm"],
            metrics["floor_mean_position_error_mm"],
            FLOOR_RESOLUTION_MM,
            "position_error_ratio_to_floor",
            "mm",
        )
        metrics.update(self.bound_metrics(true_robot, result, q_eval, per_point))
        metrics["calibration_s"] = seconds
        metrics["n_calibrated_parameters"] = float(len(result.calibrated))
        metrics["calibration_mean_deviation_before_mm"] = result.mean_deviation_before_mm
        metrics["calibration_mean_deviation_after_mm"] = result.mean_deviation_after_mm
        metrics["n_objective_evaluations"] = float(result.n_evaluations)
        if result.condition_number is not None:
            metrics["identification_condition_number"] = result.condition_number
        metrics.update({f"registration_{k}": v for k, v in reg.parameters().items()})

        log_calibration_artifacts(
            ctx, result, initial, {"fixed_points_mm": points, "n_configurations": n_configurations}
        )
        # The calibrated model in the true base frame (registration folded in): what guidance uses.
        ctx.log_text(
            robot_to_yaml(registered_robot(result.robot, reg), f"{initial.name} calibrated and registered"),
            "calibrated_registered_robot.yaml",
        )
        ctx.log_json({"calibrated": reg.parameters(), "floor": floor_reg.parameters()}, "registration.json")
        ctx.log_text(
            dh_table({"true": true_robot, "initial": initial, "calibrated": result.robot}), "dh_parameters.tsv"
        )
        ctx.log_text(error_table(metrics), "errors.tsv")
        error_histogram(
            ctx,
            {"calibrated + registered": after.position_mm},
            "position_errors.png",
            "mm",
            "position error",
            reference=("floor: true model registered", float(np.mean(floor.position_mm))),
        )
        error_histogram(
            ctx,
            {"initial": before.orientation_rad, "calibrated (not determined)": after.orientation_rad},
            "orientation_errors.png",
            "rad",
            "orientation error",
        )
        log.info(
            "%s: mean position error %.3g mm (floor %.3g mm, ratio %.3g), initial %.1f mm; intrinsic %.3g mm, "
            "predicted %.3g mm",
            true_robot.name,
            metrics["mean_position_error_mm"],
            metrics["floor_mean_position_error_mm"],
            metrics["position_error_ratio_to_floor"],
            metrics["initial_mean_position_error_mm"],
            metrics["intrinsic_mean_position_error_mm"],
            metrics.get("predicted_intrinsic_position_error_mm", float("nan")),
        )
        return metrics


def error_table(metrics: dict[str, Any]) -> str:
    """Seed Tables 5.8/5.20 layout: model, mean position error ± CI, mean orientation error ± CI; a closing
    comment says that fixed-point data do not determine the orientation."""
    rows = [
        ("initial (perturbed)", "initial_"),
        ("calibrated + registered", ""),
        ("floor (true + registered)", "floor_"),
    ]
    lines = ["model\tmean_position_error_mm\tci95_mm\tmean_orientation_error_rad\tci95_rad"]
    for label, p in rows:
        lines.append(
            f"{label}\t{metrics[f'{p}mean_position_error_mm']:.3f}\t{metrics[f'{p}mean_position_error_ci95_mm']:.3f}"
            f"\t{metrics[f'{p}mean_orientation_error_rad']:.4f}\t{metrics[f'{p}mean_orientation_error_ci95_rad']:.4f}"
        )
    for label, key in (
        ("calibrated, perfect registration (intrinsic)", "intrinsic_mean_position_error_mm"),
        ("predicted intrinsic (linearised covariance, assumed joint noise)", "predicted_intrinsic_position_error_mm"),
        (
            "predicted intrinsic (linearised covariance, noise the residuals show)",
            "predicted_intrinsic_position_error_observed_noise_mm",
        ),
    ):
        if key in metrics:
            lines.append(f"{label}\t{metrics[key]:.3f}\t\t\t")
    lines.append(orientation_comment(metrics))
    return "\n".join(lines) + "\n"


def frame_determination_counts(uncertainty: CalibrationUncertainty) -> dict[str, float]:
    """How many frames' orientations the fixed-point data leave free, and how many they fix only in part."""
    frames = list(uncertainty.frame_status().values())
    return {
        "n_frames_orientation_not_determined": float(frames.count("not determined")),
        "n_frames_orientation_partly_determined": float(frames.count("partly determined")),
    }


def orientation_comment(metrics: dict[str, Any]) -> str:
    """The closing comment of ``errors.tsv``: whether the orientation errors above are a calibration result."""
    free = metrics.get("n_frames_orientation_not_determined")
    partly = metrics.get("n_frames_orientation_partly_determined")
    if free is None or partly is None:
        which = "the tool frame"
    elif free + partly == 0:
        return "# orientation: determined by the fixed-point data for every frame"
    else:
        which = f"{free:.0f} frame(s) and only in part for {partly:.0f} (calibration.json: determination)"
    return (
        f"# orientation: not determined by the fixed-point data for {which}; tip positions leave rotations "
        "about the tip free, so these orientation errors are no calibration result"
    )


def describe(ctx: RunContext, key: str) -> str:
    source = ctx.source_of(key)
    return f"{key} (in {source})" if source else key


__all__ = ["SimulatedCalibration", "Similarity", "dh_table", "log_calibration_artifacts"]
