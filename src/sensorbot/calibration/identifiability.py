"""Which DH parameters can the fixed-point data calibrate?

Two methods:

- :func:`effective_parameters_by_perturbation` — the seed's effective-parameter identification
  (§5.4.4.2): perturb each parameter by a large amount and keep it if the mean deviation changes;
  in "deep" mode null effective parameters are nudged and the search repeated.
- :func:`identify_by_qr` — the identification-Jacobian analysis the seed names as future work
  (§5.3.2.2, §5.10): zero columns are unidentifiable; a column-pivoted QR of the normalised Jacobian
  finds a maximal independent set, the rest are linearly dependent on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import qr, svd

from sensorbot.calibration.fixed_point import FixedPointData, mean_deviation
from sensorbot.kinematics.dh import DHRobot


def effective_parameters_by_perturbation(
    robot: DHRobot,
    data: FixedPointData,
    candidates: np.ndarray,
    length_perturbation: float,
    angle_perturbation: float,
    change_tolerance: float,
    change_floor: float = 0.0,
) -> np.ndarray:
    """Mask of parameters whose large perturbation changes the mean deviation (§5.4.4.2 steps 1–7).

    A change counts when it exceeds ``change_tolerance`` × the unperturbed mean deviation and the
    absolute ``change_floor`` (float rounding of a 1000 m perturbation is ~1e-13 m).
    """
    params = robot.parameters.ravel()
    base = mean_deviation(robot, data, params)
    lengths = robot.length_mask()
    effective = np.zeros(len(params), dtype=bool)
    scale = max(abs(base), np.finfo(float).tiny)
    for k in np.flatnonzero(candidates):
        trial = params.copy()
        trial[k] += length_perturbation if lengths[k] else angle_perturbation
        effective[k] = abs(mean_deviation(robot, data, trial) - base) > max(change_tolerance * scale, change_floor)
    return effective


def nudge_null_parameters(
    robot: DHRobot,
    effective: np.ndarray,
    null_length: float,
    null_angle: float,
    nudge_length: float,
    nudge_angle: float,
) -> DHRobot:
    """Deep mode step 10: effective parameters at ≈0 length or ≈k·2π angle get a non-null value."""
    params = robot.parameters.ravel().copy()
    lengths = robot.length_mask()
    wrapped = np.abs(np.remainder(params + np.pi, 2 * np.pi) - np.pi)
    null = np.where(lengths, np.abs(params) < null_length, wrapped < null_angle)
    target = effective & null
    params[target] += np.where(lengths, nudge_length, nudge_angle)[target]
    return robot.with_parameters(params)


@dataclass(frozen=True)
class QRIdentification:
    """Result of the identification-Jacobian analysis over the candidate parameters."""

    identifiable: np.ndarray  # mask over all parameters
    unidentifiable: np.ndarray  # zero columns
    dependent: np.ndarray  # linearly dependent on the identifiable ones
    condition_number: float
    singular_values: np.ndarray


def identify_by_qr(
    jacobian: np.ndarray,
    candidates: np.ndarray,
    column_scale: np.ndarray,
    zero_tolerance: float,
    rank_tolerance: float,
    extra_rows: np.ndarray | None = None,
) -> QRIdentification:
    """Classify parameters from the identification Jacobian ``(n_residuals, n_params)``.

    Columns are multiplied by ``column_scale`` (1 for lengths, 1/L for angles with L a robot
    length in mm) so that both kinds are in mm per mm of parameter change. A column whose norm is
    below ``zero_tolerance`` times the largest is unidentifiable. The remaining columns are
    normalised and a column-pivoted QR taken; columns whose pivot ``|R_kk|`` falls below
    ``rank_tolerance`` times ``|R_00|`` are dependent.
    ``extra_rows`` (e.g. a gauge constraint, over all parameters) join the QR but not the zero test.
    """
    n = jacobian.shape[1]
    cand = np.flatnonzero(candidates)
    cols = jacobian[:, cand] * column_scale[cand]
    norms = np.linalg.norm(cols, axis=0)
    zero = norms <= zero_tolerance * max(norms.max(initial=0.0), np.finfo(float).tiny)
    unidentifiable = np.zeros(n, dtype=bool)
    unidentifiable[cand[zero]] = True
    live = cand[~zero]
    identifiable = np.zeros(n, dtype=bool)
    dependent = np.zeros(n, dtype=bool)
    if live.size == 0:
        return QRIdentification(identifiable, unidentifiable, dependent, float("inf"), np.array([]))
    normalised = cols[:, ~zero] / norms[~zero]
    if extra_rows is not None:
        extra = np.atleast_2d(extra_rows)[:, live] * column_scale[live] / norms[~zero]
        normalised = np.vstack([normalised, extra])
    _, r, perm = qr(normalised, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > rank_tolerance * diag[0]))
    identifiable[live[perm[:rank]]] = True
    dependent[live[perm[rank:]]] = True
    s = svd(normalised[:, perm[:rank]], compute_uv=False)
    return QRIdentification(identifiable, unidentifiable, dependent, float(s[0] / s[-1]), s)
