"""Experiment ``calibration_real``: a simulated lab's CSVs round-trip to the true model; bad CSVs are named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sensorbot.calibration.fixed_point import FixedPointData
from sensorbot.calibration.joint_data import TARGET_COLUMNS
from sensorbot.calibration.registration import RegistrationReadings
from sensorbot.calibration.simulation import add_joint_noise, fixed_point_protocol
from sensorbot.registry import ROBOT_MODEL, ConfigError, build
from tests.calibration.conftest import load_robot

ROTATION = Rotation.from_euler("ZYZ", [0.5, -0.4, 0.3]).as_matrix()
SHIFT = np.array([-220.0, 80.0, 350.0])  # target frame = CT of a phantom, mm


def write_fixed_point_csv(path: Path, data: FixedPointData, header: str) -> None:
    """``data`` in the fixed-point CSV format, with ``header`` as the leading comment lines."""
    lines = [f"# {line}" for line in header.strip().splitlines()]
    lines.append(",".join(["point"] + [f"q{i + 1}" for i in range(data.q.shape[1])]))
    for label, row in zip(data.point, data.q, strict=True):
        lines.append(",".join([str(label)] + [f"{v:.6f}" for v in row]))
    path.write_text("\n".join(lines) + "\n")


def write_registration_csv(path: Path, readings: RegistrationReadings, header: str) -> None:
    """``readings`` in the registration CSV format, with ``header`` as the leading comment lines."""
    lines = [f"# {line}" for line in header.strip().splitlines()]
    n_dof = readings.q.shape[1]
    lines.append(",".join(["fiducial", *[f"q{i + 1}" for i in range(n_dof)], *TARGET_COLUMNS]))
    for k, (q, y) in enumerate(zip(readings.q, readings.target, strict=True)):
        lines.append(",".join([f"F{k + 1}", *[f"{v:.6f}" for v in q], *[f"{v:.6f}" for v in y]]))
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> dict:
    """The MicroScribe's true model plays the lab's arm; its perturbed model is the nominal one."""
    out = tmp_path_factory.mktemp("lab")
    true = load_robot("microscribe_g2x")
    rng = np.random.default_rng(99)
    _, clean = fixed_point_protocol(true, rng, 5, 15)
    data = FixedPointData(q=add_joint_noise(true, clean.q, rng, 2e-4, 0.1), point=clean.point)
    q_reg = true.random_configurations(rng, 7)
    readings = RegistrationReadings(
        q=add_joint_noise(true, q_reg, rng, 2e-4, 0.1), target=true.positions(q_reg) @ ROTATION.T + SHIFT
    )
    write_fixed_point_csv(out / "fp.csv", data, "simulated lab, rad")
    write_registration_csv(out / "reg.csv", readings, "simulated lab, rad; CT mm")
    return {"true": true, "dir": out, "q_check": true.random_configurations(rng, 300)}


def run_real(run_experiment, lab: dict, fp: Path, reg: Path, *extra: str):
    return run_experiment(
        "experiment=calibration_real",
        "robot=microscribe_g2x_perturbed",
        f"task.fixed_points_path={fp}",
        f"task.registration_path={reg}",
        *extra,
    )


@pytest.mark.parametrize("calibration", ["fixed_point_lm", "fixed_point_lm_joint"])
def test_simulated_lab_round_trips_to_the_true_model(run_experiment, lab, calibration: str) -> None:
    metrics, out = run_real(
        run_experiment, lab, lab["dir"] / "fp.csv", lab["dir"] / "reg.csv", f"calibration={calibration}"
    )
    model = build(ROBOT_MODEL, {"name": "dh_file", "path": str(out / "calibrated_registered_robot.yaml")}).robot
    truth = lab["true"].positions(lab["q_check"]) @ ROTATION.T + SHIFT
    error = np.linalg.norm(model.positions(lab["q_check"]) - truth, axis=1).mean()
    nominal = load_robot("microscribe_g2x_perturbed").positions(lab["q_check"]) @ ROTATION.T + SHIFT
    # ±0.2 mrad joint noise on a 0.5 m arm is ~0.1 mm at the tip; the nominal model is off by ~100 mm.
    assert error < 0.15 < 50 < np.linalg.norm(nominal - truth, axis=1).mean()
    assert metrics["fiducial_registration_error_mm"] < 0.2
    assert metrics["mean_deviation_after_mm"] < 0.05 * metrics["mean_deviation_before_mm"]
    # The assumed noise (1 mrad) is 5x the lab's: the residuals say so.
    assert 0.01 < metrics["noise_variance_factor"] < 0.1


def test_packaged_examples_run_without_arguments(run_experiment) -> None:
    metrics, out = run_experiment("experiment=calibration_real")
    assert metrics["mean_deviation_after_mm"] < 0.1 < metrics["mean_deviation_before_mm"]
    assert "base" in (out / "calibrated_registered_robot.yaml").read_text()


def rewrite(src: Path, dst: Path, edit) -> Path:
    lines = src.read_text().splitlines()
    dst.write_text("\n".join(edit(lines)) + "\n")
    return dst


def drop_column(name: str):
    """An edit removing the column ``name`` from the header and every data row."""

    def edit(lines: list[str]) -> list[str]:
        header = next(line for line in lines if not line.startswith("#")).split(",")
        k = header.index(name)
        return [
            line if line.startswith("#") else ",".join(c for i, c in enumerate(line.split(",")) if i != k)
            for line in lines
        ]

    return edit


def garble_last_row(lines: list[str]) -> list[str]:
    cells = lines[-1].split(",")
    cells[1] = "x"
    return [*lines[:-1], ",".join(cells)]


@pytest.mark.parametrize(
    ("which", "edit", "message"),
    [
        ("fp", drop_column("q5"), r"header row: 4 joint columns .* 5 moving joints"),
        ("reg", drop_column("q5"), r"header row: 4 joint columns .* 5 moving joints"),
        ("fp", drop_column("point"), r"header row: .*missing \['point'\]"),
        ("reg", drop_column("z_mm"), r"header row: .*missing \['z_mm'\]"),
        ("fp", garble_last_row, r"row 75, column 'q1': not a number"),
    ],
)
def test_bad_csvs_are_one_line_errors_naming_file_and_row(run_experiment, lab, tmp_path, which, edit, message) -> None:
    fp, reg = lab["dir"] / "fp.csv", lab["dir"] / "reg.csv"
    if which == "fp":
        fp = rewrite(fp, tmp_path / "bad_fp.csv", edit)
    else:
        reg = rewrite(reg, tmp_path / "bad_reg.csv", edit)
    with pytest.raises(ConfigError, match=message) as info:
        run_real(run_experiment, lab, fp, reg)
    text = str(info.value)
    assert "\n" not in text and ("bad_fp.csv" in text or "bad_reg.csv" in text)


def test_too_few_configurations_for_the_parameters_cite_eq_5_8(run_experiment, lab, tmp_path) -> None:
    lines = (lab["dir"] / "fp.csv").read_text().splitlines()
    header = [x for x in lines if x.startswith("#") or x.startswith("point")]
    rows = [x for x in lines if x[:2] in ("0,", "1,", "2,")]
    keep = (
        [r for r in rows if r.startswith("0,")][:2]
        + [r for r in rows if r.startswith("1,")][:2]
        + [r for r in rows if r.startswith("2,")][:2]
    )
    fp = tmp_path / "bad_fp.csv"
    fp.write_text("\n".join(header + keep) + "\n")
    with pytest.raises(ConfigError, match=r"bad_fp\.csv: too few configurations .*Eq\. 5\.8.*\(6 data rows\)"):
        run_real(run_experiment, lab, fp, lab["dir"] / "reg.csv")


def test_collinear_fiducials_are_refused(run_experiment, lab, tmp_path) -> None:
    def on_a_line(lines: list[str]) -> list[str]:
        out = []
        for k, line in enumerate(x for x in lines if not x.startswith("#")):
            if line.startswith("fiducial"):
                out.append(line)
                continue
            cells = line.split(",")
            cells[-3:] = [f"{10.0 * k:.3f}", f"{5.0 * k:.3f}", "1.000"]
            out.append(",".join(cells))
        return out

    reg = rewrite(lab["dir"] / "reg.csv", tmp_path / "bad_reg.csv", on_a_line)
    with pytest.raises(ConfigError, match=r"bad_reg\.csv: rows 1-7: the fiducials are collinear"):
        run_real(run_experiment, lab, lab["dir"] / "fp.csv", reg)
