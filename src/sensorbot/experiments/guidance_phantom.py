"""``guidance_phantom``: automated scanning of a phantom with the emulated AESOP, VERAX and Polaris (seed ch. 4).

The whole chain of issue 8 against emulators running as separate processes:

1. **World** — the phantom (``phantom``, image coordinates) lies at ``image_in_base`` in the robot's
   base frame; the emulated AESOP simulates ``world_robot`` (the truth), the tracking uses ``robot``
   (the model; ``robot=aesop1000_perturbed`` shows what model errors do). The emulated spectrometer
   serves held-out real spectra (``serve``) of the material at the true probe tip.
2. **Registration** — the robot touches each fiducial (the "operator" steers it with the true
   kinematics, with ``touch_noise_mm`` of localisation error); the model FK of the read joints and
   the fiducials' image coordinates give ``S_T_B`` (closed-form fit, FRE per fiducial, TRE).
3. **Scan** — for each plan target: inverse kinematics of the model to the target, move (tracking
   streamed to OpenIGTLink as it moves), settle, check the probe is still, acquire, classify (the
   ``model_uri`` MLflow model, or a model trained here on ``train``), place a marker (POINT per class).
4. **AR** — with ``ar`` set: pivot-calibrate the camera's tip with the emulated Polaris, register
   the tracker to the image by touching the fiducials with it, then draw the phantom and the markers
   over a frame rendered from the true camera pose (overlay PNG logged). The camera's marker is the
   first of ``devices.tracker.tools`` (a passive tool from its ROM file, uploaded like on a real
   Polaris; none: a wired tool on port 1); every tool's status over the run (valid / missing /
   out-of-volume frames, PHINF part number and port status) is logged as ``tracker_tools.json`` and
   ``ar_tool_<name>_*`` metrics.

Everything is recorded (``session/``) and replays with ``experiment=guidance_replay``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Annotated, Any, ClassVar

import numpy as np

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.guidance_common import GuidanceRig, emulated_driver, registration_component, spectral_model
from sensorbot.guidance.live_view import live_view_metrics, open_live_view, show_scene
from sensorbot.guidance.openigtlink import IgtlServer, MarkerPublisher
from sensorbot.guidance.phantom import Phantom, plan_targets
from sensorbot.guidance.rig import move_tracking, nearest_ik, pose_from_node
from sensorbot.guidance.scan_session import (
    ScanPipeline,
    SessionRecorder,
    SpectrumClassifier,
    latency_metrics,
)
from sensorbot.guidance.tracking import ProbeTracker
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.declare import Doc, Ge, Unit, declared

log = logging.getLogger(__name__)


@EXPERIMENT.register("guidance_phantom")
@declared
class GuidancePhantom(GuidanceRig, Experiment):
    """Automated emulated phantom scan; see the module docstring for the steps and parameters."""

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "world_robot": "robot_model",
        "phantom": "config",
        "dataset": "dataset",
        "preprocess": "pipeline",
        "feature": "feature",
        "classifier": "classifier",
        "devices.robot": "device",
        "devices.spectrometer": "device",
        "devices.tracker": "device",
        "task.registration": "registration",
    }

    plan: Annotated[dict[str, Any] | None, Doc("scan plan; null: the phantom's own plan")] = None
    velocity_limits: list[float] | None = None
    settle_s: Annotated[float, Ge(0), Unit("s"), Doc("time at the target before it counts as reached")] = 0.05
    touch_noise_mm: Annotated[float, Ge(0), Unit("mm"), Doc("localisation error of each fiducial touch")] = 0.1
    ar: dict[str, Any] | None = None
    ik_restarts: Annotated[int, Ge(0), Doc("random starts of the inverse kinematics")] = 8

    def run(self, ctx: RunContext) -> dict[str, float]:
        from sensorbot.devices.emulator import EmulatorProcess
        from sensorbot.devices.verax import write_library

        phantom_node = ctx.node("phantom")
        try:
            phantom = Phantom.from_node(phantom_node)
            targets = plan_targets(self.plan or phantom_node.get("plan") or {})
        except ValueError as exc:
            raise ConfigError(f"phantom / task.plan ({ctx.source_of('phantom')}): {exc}") from exc
        model_robot = ctx.build("robot_model", "robot").robot
        world_node = ctx.node("world_robot")
        world_robot = ctx.build("robot_model", "world_robot").robot
        b_t_s_true = pose_from_node(self.image_in_base, "task.image_in_base")
        s_t_b_true = np.linalg.inv(b_t_s_true)
        ee_t_rp = np.eye(4) if self.ee_t_rp is None else np.asarray(self.ee_t_rp, dtype=float)
        # The probe is part of both robots' tool chain (world: the true probe; model: the configured one).
        world_probe = dataclasses.replace(world_robot, tool=world_robot.tool @ ee_t_rp)
        model_probe = dataclasses.replace(model_robot, tool=model_robot.tool @ ee_t_rp)
        rng = ctx.rng(11)

        data = ctx.build("dataset").load()
        served = data.subset(data.where(**self.serve_filter))
        missing = sorted(set(phantom.materials) - set(served.labels))
        if missing:
            raise ConfigError(
                f"phantom materials {missing} have no spectra among the served ones ({self.serve_filter})"
            )
        library = write_library(
            ctx.artifact_path("session/served_library.npz"), served.wavenumbers, served.intensities, served.labels
        )
        classify = SpectrumClassifier(
            spectral_model(ctx, data, self.model_uri, self.train_filter, self.model_axis_cm1), self.min_signal_counts
        )

        recorder = SessionRecorder(ctx.artifact_path("session/.keep").parent)
        classify.model.save(ctx.artifact_path("session/model.skops"))
        aesop_params: dict[str, Any] = {"robot": world_node}
        if self.velocity_limits is not None:
            aesop_params["velocity_limits"] = self.velocity_limits
        verax_params = {"library_npz": str(library), "seed": ctx.seed}
        started = time.monotonic()
        with (
            EmulatorProcess("aesop", params=aesop_params) as aesop_emu,
            EmulatorProcess("verax", params=verax_params) as verax_emu,
            IgtlServer(port=self.igtl_port, max_body_bytes=self.igtl_max_body_bytes) as server,
            open_live_view(self.live_view_settings, "guidance_phantom") as live,
        ):
            robot = emulated_driver(ctx, "devices.robot", aesop_emu.url)
            spectrometer = emulated_driver(ctx, "devices.spectrometer", verax_emu.url)
            robot.connect()
            spectrometer.connect()
            try:
                return self._scan(
                    ctx, phantom, targets, robot, spectrometer, server, recorder, classify,
                    model_probe, world_probe, s_t_b_true, rng, started, live,
                )  # fmt: skip
            finally:
                spectrometer.close()
                robot.close()
                recorder.close()

    # ------------------------------------------------------------------------------------------- scan
    def _scan(
        self, ctx, phantom, targets, robot, spectrometer, server, recorder, classify,
        model_probe, world_probe, s_t_b_true, rng, started, live=None,
    ) -> dict[str, float]:  # fmt: skip
        # --- registration: touch the fiducials (steered by the true kinematics) ----------------------
        b_t_s_true = np.linalg.inv(s_t_b_true)
        tracker = ProbeTracker(model_probe, ee_t_rp=np.eye(4))
        pipeline = ScanPipeline(tracker, classify, recorder, server, MarkerPublisher(server), live=live)
        show_scene(live, pipeline.markers, getattr(classify.model, "classes", ()), phantom)
        readings, moving_s = 0, 0.0
        _, q_now = robot.joints()
        touched = []
        for fiducial in phantom.fiducials_mm:
            goal = (
                b_t_s_true[:3, :3] @ fiducial + b_t_s_true[:3, 3] + rng.normal(0, self.touch_noise_mm / np.sqrt(3), 3)
            )
            q = nearest_ik(world_probe, goal, q_now, rng, self.ik_restarts)
            if q is None:
                raise ConfigError(
                    f"fiducial {fiducial.tolist()} mm is out of the robot's reach: move task.image_in_base"
                )
            n, s = move_tracking(robot, pipeline, q, self.settle_s)
            readings, moving_s = readings + n, moving_s + s
            _, q_now = robot.joints()
            touched.append(model_probe.positions(q_now[None])[0])
        fit = registration_component(ctx, self.registration_node).fit(np.array(touched), phantom.fiducials_mm)
        tracker.s_t_b = fit.matrix
        # --- scan ------------------------------------------------------------------------------------
        spectrometer.laser(True)
        spectrometer.dark()
        wavenumbers = spectrometer.wavenumbers()
        recorder.header(
            {
                "s_t_b": fit.matrix,
                "ee_t_rp": np.eye(4),
                "robot": ctx.node("robot"),
                "tool_probe": model_probe.tool,
                "fiducials_mm": phantom.fiducials_mm,
                "fre_per_fiducial_mm": fit.fre_per_fiducial_mm,
                "model": self.model_uri or "model.skops",
                "min_signal_counts": self.min_signal_counts,
                "wavenumbers_cm1": wavenumbers,
                "phantom": ctx.node("phantom"),
            }
        )
        s_t_b_inverse = np.linalg.inv(fit.matrix)
        unreachable = rejected_motion = 0
        truths, errors, labels = [], [], []
        scan_start = time.monotonic()
        for target in targets:
            goal = s_t_b_inverse[:3, :3] @ target + s_t_b_inverse[:3, 3]
            q = nearest_ik(model_probe, goal, q_now, rng, self.ik_restarts)
            if q is None:
                unreachable += 1
                continue
            n, s = move_tracking(robot, pipeline, q, self.settle_s)
            readings, moving_s = readings + n, moving_s + s
            for _attempt in range(3):
                _, q_before = robot.joints()
                true_tip = (s_t_b_true @ np.append(world_probe.positions(q_before[None])[0], 1.0))[:3]
                material = phantom.material_at(true_tip[None], self.material_tolerance_mm)[0]
                spectrometer.command(f"SIM SAMPLE {material or 'NONE'}")
                counts = spectrometer.intensities(correct_dark_counts=True)
                received = time.monotonic()
                _, q_after = robot.joints()
                moved = np.linalg.norm(model_probe.positions(q_after[None]) - model_probe.positions(q_before[None]))
                if moved <= self.still_tolerance_mm:
                    break
                rejected_motion += 1
            truth = {"true_label": material, "true_tip_mm": true_tip, "target_mm": target}
            marker = pipeline.on_spectrum(wavenumbers, counts, q_after, extra=truth, received_s=received)
            truths.append(material)
            labels.append(marker.label if marker else "")
            if marker is not None:
                errors.append(float(np.linalg.norm(marker.position_mm - true_tip)))
        scan_s = time.monotonic() - scan_start
        spectrometer.laser(False)
        truths_a, labels_a = np.array(truths), np.array(labels)
        placed = labels_a != ""
        metrics = {
            "n_targets": float(len(targets)),
            "n_markers": float(placed.sum()),
            "unreachable_targets": float(unreachable),
            "acquisitions_rejected_motion": float(rejected_motion),
            "marker_accuracy": float(np.mean(labels_a[placed] == truths_a[placed])) if placed.any() else float("nan"),
            "detection_accuracy": float(np.mean(placed == (truths_a != ""))) if len(truths_a) else float("nan"),
            "marker_position_error_mean_mm": float(np.mean(errors)) if errors else float("nan"),
            "marker_position_error_max_mm": float(np.max(errors)) if errors else float("nan"),
            "registration_fre_rms_mm": fit.fre_rms_mm,
            "registration_fre_max_mm": float(fit.fre_per_fiducial_mm[fit.used].max()),
            "registration_outliers": float(len(fit.outliers)),
            "registration_tre_mean_mm": float(np.mean(fit.tre_mm(targets))),  # FLE estimated from the FRE
            "tracking_rate_per_s": readings / moving_s if moving_s else float("nan"),
            **latency_metrics(pipeline),
            "scan_duration_s": scan_s,
            "session_duration_s": time.monotonic() - started,
            "recorded_tracking_samples_realtime": float(recorder.counts["tracking"]),
            **live_view_metrics(live),
        }
        rows = ["target_x_mm\ttarget_y_mm\ttarget_z_mm\ttrue\tpredicted"]
        rows += [
            f"{t[0]:.2f}\t{t[1]:.2f}\t{t[2]:.2f}\t{a}\t{b}" for t, a, b in zip(targets, truths, labels, strict=False)
        ]
        ctx.log_text("\n".join(rows) + "\n", "scan_results.tsv")
        markers = pipeline.placed
        ctx.log_json(
            [
                {"label": m.label, "confidence_percent": m.confidence_percent, "position_mm": m.position_mm}
                for m in markers
            ],
            "markers.json",
        )
        if self.ar is not None:
            metrics.update(self._ar(ctx, phantom, markers, pipeline.markers, rng))
        for path in sorted(recorder.folder.glob("*")):
            if path.is_file():
                ctx.log_artifact(path, "session")
        return metrics

    # --------------------------------------------------------------------------------------------- AR
    def _ar(
        self, ctx: RunContext, phantom: Any, markers: list, publisher: Any, rng: np.random.Generator
    ) -> dict[str, float]:
        import matplotlib.pyplot as plt

        from sensorbot.devices.emulator import EmulatorProcess
        from sensorbot.devices.polaris import load_tools
        from sensorbot.guidance.ar_session import ARSetup, augment

        setup = ARSetup.from_node(dict(self.ar or {}), phantom.fiducials_mm.mean(axis=0).tolist())
        try:
            loaded = load_tools(ctx.node("devices.tracker").get("tools") or [])
        except ValueError as exc:
            raise ConfigError(f"devices.tracker.{exc}") from None
        # The emulated room holds the tools the tracker is told about; the scripted scene puts the
        # tracker nearer the phantom than a Polaris' characterized volume, which is not studied here.
        world = [{"name": t.name, "rom": t.rom_path} for t in loaded] or [{"handle": 1, "name": "port01"}]
        registration = registration_component(ctx, self.registration_node)
        with EmulatorProcess("polaris", params={"tools": world, "volume_mm": None}) as emu:
            polaris = emulated_driver(ctx, "devices.tracker", emu.url)
            polaris.connect()
            try:
                outcome = augment(
                    polaris, setup, phantom, markers, publisher, registration.fit, world[0]["name"],
                    self.touch_noise_mm, rng,
                )  # fmt: skip
            finally:
                polaris.close()
        ctx.log_json(outcome.tool_report, "tracker_tools.json")
        ctx.log_figure(outcome.figure, "ar_overlay.png")
        plt.close(outcome.figure)
        return outcome.metrics
