"""The AR step of a phantom scan (seed §4.4.7): pivot-calibrate a tracked camera, register it, overlay the markers.

With a tracker driver that can place its tools (the emulated Polaris' ``SIMPOSE``), :func:`augment`
pivots the camera about its tip resting in the first fiducial's divot (tip offset by
:func:`~sensorbot.guidance.fiducial.pivot_calibration`), touches every fiducial with the
calibrated tip to register the tracker to the image, then renders the phantom from the true camera pose
and draws the phantom model and the classification markers over it from the tracked pose
(:mod:`sensorbot.guidance.ar_overlay`): what the overlay shows is the error of the whole tracked chain.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sensorbot.guidance.ar_overlay import Camera, look_at, overlay_figure, project, render_frame
from sensorbot.guidance.fiducial import pivot_calibration
from sensorbot.guidance.rig import pose_from_node, quaternion_wxyz
from sensorbot.registry import ConfigError


@dataclass(frozen=True)
class ARSetup:
    """The camera and where things are (``task.ar``): intrinsics, ``S_T_tracker``, ``marker_T_camera``, the
    camera's tip in its marker frame (mm), the viewpoint (mm, image frame) and the number of pivot poses."""

    camera: Camera
    s_t_tracker: np.ndarray
    marker_t_camera: np.ndarray
    tip_in_marker_mm: np.ndarray
    eye_mm: Any
    look_at_mm: Any
    pivot_poses: int

    @classmethod
    def from_node(cls, ar: Mapping[str, Any], default_look_at_mm: Any, where: str = "task.ar") -> ARSetup:
        try:
            return cls(
                camera=Camera.from_node(ar["camera"]),
                s_t_tracker=pose_from_node(ar.get("tracker_in_image"), f"{where}.tracker_in_image"),
                marker_t_camera=pose_from_node(ar.get("camera_in_marker"), f"{where}.camera_in_marker"),
                tip_in_marker_mm=np.asarray(ar.get("tip_in_marker_mm", [0.0, 0.0, -120.0]), dtype=float),
                eye_mm=ar["eye_mm"],
                look_at_mm=ar.get("look_at_mm", default_look_at_mm),
                pivot_poses=int(ar.get("pivot_poses", 12)),
            )
        except KeyError as exc:
            raise ConfigError(f"{where}: missing {exc.args[0]!r}") from None


@dataclass
class AROutcome:
    """What the AR step logs: each tool's frame counts and port status, the overlay figure, the metrics."""

    tool_report: list[dict[str, Any]]
    figure: Any
    metrics: dict[str, float]


def augment(
    polaris: Any,
    setup: ARSetup,
    phantom: Any,
    markers: list,
    publisher: Any,
    fit_registration: Callable[[np.ndarray, np.ndarray], Any],
    camera_tool: str,
    touch_noise_mm: float,
    rng: np.random.Generator,
) -> AROutcome:
    """Run the AR step against a connected ``polaris`` driver (see the module docstring).

    ``markers``: the placed markers (``label``, ``position_mm``); ``publisher``: their colours
    (``color(label)``, RGBA 0–255); ``fit_registration(points, fiducials_mm)``: the configured fiducial
    registration; ``camera_tool``: the name of the camera's marker tool; ``touch_noise_mm``: the
    localisation error of each touch (mm, RMS over three axes).
    """
    tip = setup.tip_in_marker_mm
    tracker_t_s = np.linalg.inv(setup.s_t_tracker)
    counts: dict[str, dict[str, int]] = {}

    def place(pose: np.ndarray) -> None:
        values = " ".join(f"{v:.6f}" for v in [*pose[:3, 3], *quaternion_wxyz(pose[:3, :3])])
        polaris.command("SIMPOSE", f"{polaris.handle_of(camera_tool):02X} {values}")

    def read() -> np.ndarray:
        frame = polaris.read_frame()
        for handle, seen in frame.tools.items():
            status = counts.setdefault(frame.names[handle], {"valid": 0, "missing": 0, "out_of_volume": 0})
            status["valid" if seen.status == "valid" else "missing"] += 1
            status["out_of_volume"] += seen.out_of_volume
        return frame.tool(camera_tool).matrix()

    # Pivot calibration: rotate the camera about its tip resting in a divot.
    pivot = (tracker_t_s @ np.append(phantom.fiducials_mm[0], 1.0))[:3]
    poses = []
    for rotvec in rng.normal(0, 0.35, (setup.pivot_poses, 3)):
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
        pose[:3, 3] = pivot - pose[:3, :3] @ tip
        place(pose)
        poses.append(read())
    calibration = pivot_calibration(np.array(poses))
    # Register the tracker to the image: touch each fiducial with the camera's tip.
    tips = []
    for fiducial in phantom.fiducials_mm:
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec(rng.normal(0, 0.3, 3)).as_matrix()
        at = (tracker_t_s @ np.append(fiducial, 1.0))[:3] + rng.normal(0, touch_noise_mm / np.sqrt(3), 3)
        pose[:3, 3] = at - pose[:3, :3] @ tip
        place(pose)
        measured = read()
        tips.append(measured[:3, :3] @ calibration.tip_offset_mm + measured[:3, 3])
    registration = fit_registration(np.array(tips), phantom.fiducials_mm)
    # View the phantom: the true camera pose gives the frame, the tracked one the overlay.
    s_t_camera_true = look_at(setup.eye_mm, setup.look_at_mm)
    place(tracker_t_s @ s_t_camera_true @ np.linalg.inv(setup.marker_t_camera))
    s_t_camera = registration.matrix @ read() @ setup.marker_t_camera
    tool_report = [
        {"name": name, **counts.get(name, {}), **polaris.port_info(handle)}
        for handle, name in sorted(polaris.names.items())
    ]
    tool_metrics = {
        f"ar_tool_{entry['name']}_{kind}_frames": float(entry.get(kind, 0))
        for entry in tool_report
        for kind in ("valid", "missing", "out_of_volume")
    }
    camera = setup.camera
    model_points = [solid.surface_points(600, rng) for solid in phantom.solids]
    palette = {label: np.array(publisher.color(label)[:3]) / 255 for label in phantom.materials}
    frame = render_frame(
        model_points, [0.35 + 0.4 * palette[s.material] for s in phantom.solids], s_t_camera_true, camera
    )
    positions = np.array([m.position_mm for m in markers]).reshape(-1, 3)
    colors = [(*palette.get(m.label, np.ones(3)), 1.0) for m in markers]
    figure = overlay_figure(
        frame, model_points, positions, colors, [m.label for m in markers], s_t_camera, camera,
        title=f"AR overlay: {len(markers)} markers",
    )  # fmt: skip
    check = np.vstack([*model_points, positions])
    true_uv, front = project(check, s_t_camera_true, camera)
    est_uv, _ = project(check, s_t_camera, camera)
    metrics = {
        "ar_pivot_rms_mm": calibration.rms_mm,
        "ar_tip_offset_error_mm": float(np.linalg.norm(calibration.tip_offset_mm - tip)),
        "ar_registration_fre_rms_mm": registration.fre_rms_mm,
        "ar_reprojection_error_mean_px": float(np.nanmean(np.linalg.norm(true_uv - est_uv, axis=1)[front])),
        **tool_metrics,
    }
    return AROutcome(tool_report, figure, metrics)
