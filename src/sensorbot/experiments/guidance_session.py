"""``guidance_session``: a hand-held scan session with the emulated MicroScribe arm and VERAX (seed §4.4.1–4.4.6).

The seed's operator moved the Raman probe on a MicroScribe by hand, registered the arm to the skull's
CT by touching seven fiducials, then scanned objects; each scan was classified and marked in Slicer.
Here the operator is scripted: the experiment plans a trajectory (inverse kinematics of the *true*
arm, ``world_robot``) that rests on each fiducial and then on each scan target, pressing the pedal
while resting (``trigger: pedal``) — or the session is triggered by API call at the scripted rest
times (``trigger: scripted``). The emulated arm plays that trajectory in its own process; the session
only sees the arm's packets, like with a real arm:

* every streamed joint sample (read by a thread, :class:`ArmReader`) → forward kinematics of the
  arm *model* (``robot``) with the probe offset (Eq. 4.3) → ``S_T_RP`` (Eq. 4.4) → OpenIGTLink
  TRANSFORM, recorded; no sample for ``stale_after_s`` (e.g. while the driver reconnects) sends a
  STATUS "probe lost" to Slicer at once, and "tracking" when samples resume;
* the first pedal presses touch the fiducials → fiducial registration (closed form, FRE per fiducial);
* each later trigger: wait ``acquisition_s`` while checking the probe stays within
  ``still_tolerance_mm``, acquire, classify, place a marker at the tip; a moving probe is rejected.

``arm_faults`` injects faults into the arm's link (see :mod:`sensorbot.devices.emulator`); the
recording then shows every accepted sample once, in order. Replay with ``experiment=guidance_replay``.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
from typing import Annotated, Any, ClassVar, Literal

import numpy as np

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.experiments.guidance_common import GuidanceRig, emulated_driver, registration_component, spectral_model
from sensorbot.guidance.live_view import live_view_metrics, open_live_view, show_scene
from sensorbot.guidance.rig import pose_from_node
from sensorbot.guidance.scan_session import latency_metrics
from sensorbot.registry import EXPERIMENT, ConfigError
from sensorbot.registry.checks import check_faults, check_points_mm
from sensorbot.registry.declare import Doc, Ge, Gt, Unit, declared

log = logging.getLogger(__name__)


class ArmReader:
    """Reads the arm's stream in a thread, so the session notices a silent arm while the driver reconnects.

    The thread spends its time blocked in the serial read (which releases the GIL); the session takes
    samples with :meth:`next`, which returns None when none came within the timeout and re-raises a
    failure of the driver.
    """

    def __init__(self, arm: Any) -> None:
        self.arm = arm
        self.samples: queue.Queue[Any] = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="arm-reader", daemon=True)
        self.error: BaseException | None = None

    def start(self) -> ArmReader:
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.samples.put(self.arm.read_stream_sample())
            except Exception as exc:  # noqa: BLE001 - handed to the session thread, which re-raises it
                if not self._stop.is_set():
                    self.error = exc
                    self.samples.put(exc)
                return

    def next(self, timeout_s: float) -> Any:
        try:
            item = self.samples.get(timeout=timeout_s)
        except queue.Empty:
            return None
        if isinstance(item, BaseException):
            raise item
        return item

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


@EXPERIMENT.register("guidance_session")
@declared
class GuidanceSession(GuidanceRig, Experiment):
    """Scripted hand-held session; see the module docstring."""

    nodes: ClassVar[dict[str, str]] = {
        "robot": "robot_model",
        "world_robot": "robot_model",
        "phantom": "config",
        "dataset": "dataset",
        "preprocess": "pipeline",
        "feature": "feature",
        "classifier": "classifier",
        "devices.arm": "device",
        "devices.spectrometer": "device",
        "task.registration": "registration",
    }

    targets_mm: Annotated[
        list[list[float]] | None, Doc("scan targets in image coordinates, mm; null: each object's centre")
    ] = None
    trigger: Annotated[
        Literal["pedal", "scripted"], Doc("pedal presses, or API-call triggers at the scripted rest times")
    ] = "pedal"
    move_s: Annotated[float, Gt(0), Unit("s"), Doc("scripted move between touches")] = 0.4
    rest_s: Annotated[float, Gt(0), Unit("s"), Doc("scripted rest at a touch")] = 0.5
    acquisition_s: Annotated[float, Gt(0), Unit("s"), Doc("integration of one spectrum, < rest_s")] = 0.15
    still_tolerance_mm: Annotated[float, Ge(0), Unit("mm"), Doc("tip motion during an acquisition")] = 0.5
    stale_after_s: Annotated[float, Gt(0), Unit("s"), Doc("a silent arm is reported after")] = 0.5
    stream_rate_hz: Annotated[float, Gt(0), Unit("Hz"), Doc("the emulated arm's stream")] = 200.0
    arm_faults: list[dict[str, Any]] | None = None

    def check_relations(self) -> None:
        super().check_relations()
        check_faults("arm_faults", self.arm_faults)
        check_points_mm("targets_mm", self.targets_mm)
        if self.acquisition_s >= self.rest_s:
            raise ValueError(f"acquisition_s ({self.acquisition_s}) must be shorter than rest_s ({self.rest_s})")

    def _script(self, world_probe: Any, points_base: np.ndarray, rng: np.random.Generator) -> tuple[list, np.ndarray]:
        """Arm waypoints resting on each point (pedal pressed mid-rest) and the rest-centre times."""
        from sensorbot.kinematics.ik import ik_position

        q = np.zeros(world_probe.n_dof) + [0.0, 0.8, -0.8, 0.0, 0.5]
        waypoints: list[dict[str, Any]] = [{"t_s": 0.0, "joints_rad": q.tolist()}]
        t, press_times = 1.0, []
        for point in points_base:
            starts = np.vstack([q, world_probe.random_configurations(rng, 8)])
            result = ik_position(world_probe, np.repeat(point[None], len(starts), 0), starts, tol_mm=1e-6)
            if not result.converged.any():
                raise ConfigError(f"point {point.tolist()} (base frame, mm) is out of the arm's reach")
            good = np.flatnonzero(result.converged)
            q = result.q[good[np.argmin(np.abs(result.q[good] - q).sum(axis=1))]]
            t += self.move_s
            press = t + 0.1
            waypoints += [
                {"t_s": t, "joints_rad": q.tolist()},
                {"t_s": press, "joints_rad": q.tolist(), "buttons": 1},
                {"t_s": press + 0.05, "joints_rad": q.tolist()},
                {"t_s": t + self.rest_s, "joints_rad": q.tolist()},
            ]
            press_times.append(press)
            t += self.rest_s
        waypoints.append({"t_s": t + 1.0, "joints_rad": q.tolist()})
        return waypoints, np.array(press_times)

    def run(self, ctx: RunContext) -> dict[str, float]:
        from sensorbot.devices.emulator import EmulatorProcess
        from sensorbot.devices.verax import write_library
        from sensorbot.guidance.openigtlink import IgtlServer
        from sensorbot.guidance.phantom import Phantom
        from sensorbot.guidance.scan_session import ScanPipeline, SessionRecorder, SpectrumClassifier
        from sensorbot.guidance.tracking import EE_T_RP_SEED, ProbeTracker

        phantom = Phantom.from_node(ctx.node("phantom"))
        targets = np.asarray(
            self.targets_mm if self.targets_mm is not None else [s.center_mm for s in phantom.solids], dtype=float
        )
        model_robot = ctx.build("robot_model", "robot").robot
        world_robot = ctx.build("robot_model", "world_robot").robot
        ee_t_rp = EE_T_RP_SEED if self.ee_t_rp is None else np.asarray(self.ee_t_rp, dtype=float)
        world_probe = dataclasses.replace(world_robot, tool=world_robot.tool @ ee_t_rp)
        model_probe = dataclasses.replace(model_robot, tool=model_robot.tool @ ee_t_rp)
        b_t_s = pose_from_node(self.image_in_base, "task.image_in_base")
        s_t_b_true = np.linalg.inv(b_t_s)
        rng = ctx.rng(21)
        touches = np.vstack([phantom.fiducials_mm, targets])
        waypoints, press_times = self._script(world_probe, touches @ b_t_s[:3, :3].T + b_t_s[:3, 3], rng)
        n_fiducials = len(phantom.fiducials_mm)

        data = ctx.build("dataset").load()
        served = data.subset(data.where(**self.serve_filter))
        library = write_library(
            ctx.artifact_path("session/served_library.npz"), served.wavenumbers, served.intensities, served.labels
        )
        classify = SpectrumClassifier(
            spectral_model(ctx, data, self.model_uri, self.train_filter, self.model_axis_cm1), self.min_signal_counts
        )
        recorder = SessionRecorder(ctx.artifact_path("session/.keep").parent)
        classify.model.save(ctx.artifact_path("session/model.skops"))

        arm_params = {"waypoints": waypoints, "stream_rate_hz": self.stream_rate_hz}
        with (
            EmulatorProcess("verax", params={"library_npz": str(library), "seed": ctx.seed}) as verax_emu,
            EmulatorProcess("microscribe", params=arm_params, faults=self.arm_faults or [], seed=ctx.seed) as arm_emu,
            IgtlServer(port=self.igtl_port, max_body_bytes=self.igtl_max_body_bytes) as server,
            open_live_view(self.live_view_settings, "guidance_session", self.stale_after_s) as live,
        ):
            arm = emulated_driver(ctx, "devices.arm", arm_emu.url)
            spectrometer = emulated_driver(ctx, "devices.spectrometer", verax_emu.url)
            arm.connect()
            spectrometer.connect()
            try:
                tracker = ProbeTracker(model_probe, ee_t_rp=np.eye(4), stale_after_s=self.stale_after_s)
                pipeline = ScanPipeline(tracker, classify, recorder, server, live=live)
                show_scene(live, pipeline.markers, getattr(classify.model, "classes", ()), phantom)
                return self._session(
                    ctx, arm, spectrometer, pipeline, recorder, phantom, waypoints, press_times, n_fiducials,
                    world_probe, model_probe, s_t_b_true, targets,
                )  # fmt: skip
            finally:
                arm.close()
                spectrometer.close()
                recorder.close()

    def _session(
        self, ctx, arm, spectrometer, pipeline, recorder, phantom, waypoints, press_times, n_fiducials,
        world_probe, model_probe, s_t_b_true, targets,
    ) -> dict[str, float]:  # fmt: skip
        spectrometer.laser(True)
        spectrometer.dark()
        wavenumbers = spectrometer.wavenumbers()
        script_t = np.array([w["t_s"] for w in waypoints])
        script_q = np.array([w["joints_rad"] for w in waypoints])
        end_time = script_t[-1]
        arm.start_stream()
        reader = ArmReader(arm).start()
        touched_base: list[np.ndarray] = []
        fit = None
        pending_scripted = list(press_times)
        triggers = rejected = 0
        truths, labels, errors = [], [], []
        last_buttons, lost, stale_events = 0, False, 0
        device_times: list[float] = []
        started = time.monotonic()
        try:
            while True:
                sample = reader.next(self.stale_after_s)
                if sample is None:
                    # Nothing from the arm for stale_after_s (e.g. it is reconnecting): the probe is lost.
                    if not lost:
                        lost, stale_events = True, stale_events + 1
                    if arm.link.is_open:
                        pipeline.tracking_status("lost", f"no arm sample for {self.stale_after_s} s")
                    else:
                        pipeline.tracking_status("reconnecting", "the arm's link is down; reconnecting")
                    continue
                if lost:
                    lost = False
                    pipeline.tracking_status("tracking")
                t = sample.device_time_s
                if device_times and t <= device_times[-1]:
                    continue  # a sample from before a reconnect: already recorded
                device_times.append(t)
                pipeline.on_joints(sample.joints_rad, t, host_time_s=sample.host_time_s)
                pressed = bool(sample.buttons & 1) and not last_buttons & 1
                last_buttons = sample.buttons
                if self.trigger == "scripted":
                    pressed = bool(pending_scripted) and t >= pending_scripted[0]
                    if pressed:
                        pending_scripted.pop(0)
                if pressed:
                    triggers += 1
                    if len(touched_base) < n_fiducials:
                        touched_base.append(model_probe.positions(sample.joints_rad[None])[0])
                        if len(touched_base) == n_fiducials:
                            registration = registration_component(ctx, self.registration_node)
                            fit = registration.fit(np.array(touched_base), phantom.fiducials_mm)
                            pipeline.tracker.s_t_b = fit.matrix
                            recorder.header(self._header(ctx, fit, model_probe, wavenumbers))
                    else:
                        outcome = self._scan(
                            reader, spectrometer, pipeline, phantom, sample, script_t, script_q, world_probe,
                            model_probe, s_t_b_true, wavenumbers, device_times,
                        )  # fmt: skip
                        if outcome is None:
                            rejected += 1
                        else:
                            truth, label, error = outcome
                            truths.append(truth)
                            labels.append(label)
                            if error is not None:
                                errors.append(error)
                if t >= end_time:
                    break
        finally:
            reader.stop()
        elapsed = time.monotonic() - started
        truths_a, labels_a = np.array(truths), np.array(labels)
        placed = labels_a != ""
        times = np.array(device_times)
        metrics = {
            "n_triggers": float(triggers),
            "n_scans": float(len(truths)),
            "n_markers": float(placed.sum()),
            "acquisitions_rejected_motion": float(rejected),
            "marker_accuracy": float(np.mean(labels_a[placed] == truths_a[placed])) if placed.any() else float("nan"),
            "marker_position_error_mean_mm": float(np.mean(errors)) if errors else float("nan"),
            "marker_position_error_max_mm": float(np.max(errors)) if errors else float("nan"),
            "registration_fre_rms_mm": fit.fre_rms_mm if fit is not None else float("nan"),
            "registration_outliers": float(len(fit.outliers)) if fit is not None else float("nan"),
            # Expected TRE at the scan targets, FLE estimated from the FRE (Fitzpatrick 1998).
            "registration_tre_mean_mm": float(np.mean(fit.tre_mm(targets))) if fit is not None else float("nan"),
            "tracking_rate_per_s": len(times) / elapsed,
            **latency_metrics(pipeline),
            "recorded_tracking_samples_realtime": float(recorder.counts["tracking"]),
            "recorded_duplicate_samples": float(len(times) - len(np.unique(times))),
            "arm_dropped_packets": float(arm.dropped_packets),
            "arm_reconnects": float(arm.link.stats.reconnects),
            "tracking_lost_events_realtime": float(stale_events),
            "session_duration_s": elapsed,
            **live_view_metrics(pipeline.live),
        }
        if fit is None:
            log.warning("session ended before all %d fiducials were touched: no registration", n_fiducials)
        for path in sorted(recorder.folder.glob("*")):
            if path.is_file():
                ctx.log_artifact(path, "session")
        return metrics

    def _header(self, ctx: RunContext, fit: Any, model_probe: Any, wavenumbers: np.ndarray) -> dict[str, Any]:
        return {
            "s_t_b": fit.matrix,
            "ee_t_rp": np.eye(4),
            "robot": ctx.node("robot"),
            "tool_probe": model_probe.tool,
            "fiducials_mm": fit.fixed,
            "fre_per_fiducial_mm": fit.fre_per_fiducial_mm,
            "model": "model.skops" if self.model_uri is None else self.model_uri,
            "min_signal_counts": self.min_signal_counts,
            "wavenumbers_cm1": wavenumbers,
            "phantom": ctx.node("phantom"),
        }

    def _scan(
        self, reader, spectrometer, pipeline, phantom, sample, script_t, script_q, world_probe, model_probe,
        s_t_b_true, wavenumbers, device_times,
    ) -> tuple[str, str, float | None] | None:  # fmt: skip
        """One acquisition at a trigger; None if the probe moved during it."""
        t0 = sample.device_time_s
        true_q = np.array([np.interp(t0, script_t, script_q[:, j]) for j in range(script_q.shape[1])])
        true_tip = (s_t_b_true @ np.append(world_probe.positions(true_q[None])[0], 1.0))[:3]
        material = phantom.material_at(true_tip[None], self.material_tolerance_mm)[0]
        spectrometer.command(f"SIM SAMPLE {material or 'NONE'}")
        counts = spectrometer.intensities(correct_dark_counts=True)
        received = time.monotonic()
        # Drain the samples streamed during the acquisition: the probe must have stayed still.
        tips = [model_probe.positions(sample.joints_rad[None])[0]]
        while True:
            follow = reader.next(self.stale_after_s)
            if follow is None:
                log.info("arm silent during an acquisition: scan rejected")
                return None
            if follow.device_time_s <= device_times[-1]:
                continue
            device_times.append(follow.device_time_s)
            pipeline.on_joints(follow.joints_rad, follow.device_time_s, host_time_s=follow.host_time_s)
            tips.append(model_probe.positions(follow.joints_rad[None])[0])
            if follow.device_time_s - t0 >= self.acquisition_s:
                break
        spread = float(np.max(np.linalg.norm(np.array(tips) - tips[0], axis=1)))
        if spread > self.still_tolerance_mm:
            log.info("probe moved %.2f mm during the acquisition: scan rejected", spread)
            return None
        truth = {"true_label": material, "true_tip_mm": true_tip}
        marker = pipeline.on_spectrum(wavenumbers, counts, sample.joints_rad, extra=truth, received_s=received)
        error = float(np.linalg.norm(marker.position_mm - true_tip)) if marker is not None else None
        return material, (marker.label if marker else ""), error
