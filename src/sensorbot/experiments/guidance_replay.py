"""``guidance_replay``: replay a recorded scan session through the same pipeline and check it agrees.

A session folder (``session/`` of a ``guidance_phantom`` or ``guidance_session`` run, on disk or as
the artifacts of an MLflow ``run_id``) holds the header (registration, robot model, probe, spectral
axis, classifier) and the append-only event streams. The replay rebuilds the tracker and the
classifier from the header, feeds every recorded joint reading and spectrum to
:class:`~sensorbot.guidance.scan_session.ScanPipeline` (optionally streaming to OpenIGTLink again, e.g.
to 3D Slicer, and to the live view's page) and compares the classifications and markers with the
recorded ones. ``speed`` paces it (1 = the recorded pace, 4 = four times faster, null = as fast as
possible); ``step`` starts it paused, advanced one spectrum at a time from the live view's page.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np

from sensorbot.experiments.base import Experiment, RunContext
from sensorbot.guidance.live_view import LiveViewSettings, live_view_metrics, open_live_view, show_scene
from sensorbot.guidance.replay_control import ReplayControl, checked_speed
from sensorbot.registry import EXPERIMENT, ROBOT_MODEL, ConfigError, build
from sensorbot.registry.declare import Doc, Gt, declared

log = logging.getLogger(__name__)


@EXPERIMENT.register("guidance_replay")
@declared
class GuidanceReplay(Experiment):
    """Replay ``session`` (a folder) or the ``session`` artifacts of MLflow run ``run_id``.

    ``igtl_port`` streams the replay to OpenIGTLink (null: no streaming); ``live_view`` shows it in
    the browser (:mod:`sensorbot.guidance.live_view`); ``speed`` and ``step`` pace it (module docstring).
    """

    nodes: ClassVar[dict[str, str]] = {}

    session: Annotated[str | None, Doc("a recorded session folder; or give run_id")] = None
    run_id: Annotated[str | None, Doc("an MLflow run whose artifacts hold session/")] = None
    igtl_port: Annotated[int | None, Doc("stream the replay to OpenIGTLink on this port; null: no streaming")] = None
    speed: Annotated[float, Gt(0), Doc("x the recorded pace; null: as fast as possible")] | None = None
    step: Annotated[bool, Doc("start paused; each Step on the live view's page plays up to the next spectrum")] = False
    live_view: dict[str, Any] | None = None

    def check_relations(self) -> None:
        if (self.session is None) == (self.run_id is None):
            raise ValueError(
                "set exactly one of task.session=<the session/ folder of a guidance_phantom or guidance_session "
                "run> or task.run_id=<its MLflow run id>"
            )
        checked_speed(self.speed, "task.speed")
        if self.step and not self.live_view_settings.enabled:
            raise ConfigError("task.step: a step-by-step replay is driven from the live view; set task.live_view.port")

    @property
    def live_view_settings(self) -> LiveViewSettings:
        return LiveViewSettings.from_node(self.live_view)

    def _folder(self, ctx: RunContext) -> Path:
        if self.session is not None:
            folder = Path(self.session).expanduser()
            if not (folder / "session.json").is_file():
                raise ConfigError(
                    f"task.session: {folder} holds no session.json; set task.session=<the session/ folder of a "
                    "guidance_phantom or guidance_session run>, or task.session=null task.run_id=<its MLflow run id>."
                )
            return folder
        from mlflow import MlflowClient
        from mlflow.exceptions import MlflowException

        uri = ctx.tracking_uri
        if uri is None:
            raise ConfigError(f"task.run_id: {self.run_id} names an MLflow run; set tracking.uri=<its store>.")
        try:
            folder = Path(MlflowClient(uri).download_artifacts(self.run_id, "session", str(ctx.output_dir)))
        except (MlflowException, OSError) as exc:
            raise ConfigError(
                f"task.run_id: cannot read the session artifacts of run {self.run_id} in {uri} ({exc}); "
                "set tracking.uri=<the store that holds the run>."
            ) from None
        if not (folder / "session.json").is_file():
            raise ConfigError(f"task.run_id: run {self.run_id} in {uri} has no session/session.json artifact.")
        return folder

    def run(self, ctx: RunContext) -> dict[str, float]:
        from sensorbot.guidance.openigtlink import IgtlServer
        from sensorbot.guidance.phantom import Phantom
        from sensorbot.guidance.scan_session import ScanPipeline, SpectrumClassifier, read_header, read_stream
        from sensorbot.guidance.tracking import ProbeTracker
        from sensorbot.spectra.model_bundle import SpectralModel

        folder = self._folder(ctx)
        header = read_header(folder)
        robot = build(ROBOT_MODEL, header["robot"], where="session.json robot").robot
        robot = dataclasses.replace(robot, tool=np.asarray(header["tool_probe"], dtype=float))
        tracker = ProbeTracker(robot, ee_t_rp=header["ee_t_rp"], s_t_b=header["s_t_b"])
        model_ref = header["model"]
        if (folder / str(model_ref)).is_file():
            model = SpectralModel.load(folder / str(model_ref))
        else:
            from sensorbot.experiments.raman_classify import load_model

            model = load_model(str(model_ref), ctx.tracking_uri)
        classify = SpectrumClassifier(model, float(header["min_signal_counts"]))
        wavenumbers = np.asarray(header["wavenumbers_cm1"], dtype=float)
        server = IgtlServer(port=self.igtl_port).start() if self.igtl_port is not None else None
        control = ReplayControl(checked_speed(self.speed, "task.speed"), paused=self.step)
        try:
            with open_live_view(self.live_view_settings, f"replay of {folder}", on_control=control.command) as live:
                pipeline = ScanPipeline(tracker, classify, recorder=None, server=server, live=live)
                phantom = Phantom.from_node(header["phantom"]) if header.get("phantom") else None
                show_scene(live, pipeline.markers, getattr(model, "classes", ()), phantom, header.get("fiducials_mm"))
                if live is not None:
                    live.status("replay", "step by step" if self.step else "recorded session")
                    control.on_change = lambda state: live.control(**state)
                tracking, spectra, elapsed = self._play(folder, pipeline, control, live, wavenumbers)
                metrics = live_view_metrics(live)
        finally:
            control.close()
            if server is not None:
                server.stop()
        recorded_labels = {
            r["seq"]: (r["label"], r["confidence_percent"]) for r in read_stream(folder, "classifications")
        }
        recorded_markers = {r["seq"]: np.asarray(r["position_mm"]) for r in read_stream(folder, "markers")}
        replayed = {m.seq: m for m in pipeline.placed}
        label_mismatches = sum(
            1
            for r in spectra
            if recorded_labels.get(r["seq"], ("?",))[0] != (replayed[r["seq"]].label if r["seq"] in replayed else "")
        )
        common = sorted(set(recorded_markers) & set(replayed))
        position_diff = [float(np.linalg.norm(recorded_markers[s] - replayed[s].position_mm)) for s in common]
        confidence_diff = [
            abs(recorded_labels[s][1] - replayed[s].confidence_percent) for s in common if s in recorded_labels
        ]
        truth = {r["seq"]: r.get("true_label") for r in spectra}
        correct = [truth[s] == m.label for s, m in replayed.items() if truth.get(s) is not None]
        ctx.log_json(
            [{"seq": m.seq, "label": m.label, "position_mm": m.position_mm} for m in pipeline.placed], "markers.json"
        )
        return {
            "replayed_tracking_samples": float(len(tracking)),
            "replayed_spectra": float(len(spectra)),
            "replayed_markers": float(len(replayed)),
            "recorded_markers": float(len(recorded_markers)),
            "replay_label_mismatches": float(label_mismatches),
            "replay_marker_max_difference_mm": max(position_diff, default=0.0),
            "replay_confidence_max_difference_percent": max(confidence_diff, default=0.0),
            "marker_accuracy": float(np.mean(correct)) if correct else float("nan"),
            "replay_duration_s": elapsed,
            **metrics,
        }

    def _play(
        self, folder: Path, pipeline: Any, control: ReplayControl, live: Any, wavenumbers: np.ndarray
    ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], float]:
        """Feed the recorded events to ``pipeline`` in recorded order, paced by ``control``."""
        from sensorbot.guidance.scan_session import read_stream

        tracking = list(read_stream(folder, "tracking"))
        spectra = list(read_stream(folder, "spectra"))
        events = sorted(
            [(r["host_time_s"], 0, r) for r in tracking] + [(r["host_time_s"], 1, r) for r in spectra],
            key=lambda e: (e[0], e[1]),
        )
        start = time.monotonic()
        done_spectra = 0
        if live is not None:
            live.control(event=0, events=len(events), spectra_done=0, spectra=len(spectra), **control.state())
        for number, (stamp, kind, record) in enumerate(events, 1):
            control.wait(stamp)
            if kind == 0:
                pipeline.on_joints(np.asarray(record["joints"]), record["device_time_s"], host_time_s=time.monotonic())
            else:
                pipeline.on_spectrum(
                    wavenumbers, np.asarray(record["counts"]), np.asarray(record["joints"]), seq=record["seq"]
                )
                done_spectra += 1
            control.done(kind == 1)
            if live is not None:
                live.control(event=number, events=len(events), spectra_done=done_spectra, spectra=len(spectra),
                             **control.state())  # fmt: skip
        return tracking, spectra, time.monotonic() - start
