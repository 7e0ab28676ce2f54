"""Scan sessions: the tracking → acquisition → classification → marker pipeline, recorded and replayable.

Seed §4.4.5–4.4.6: each scan's spectrum is classified and a coloured marker placed at the probe tip
in the visualisation. :class:`ScanPipeline` does that for live devices and for a recording alike, so
a replay goes through the very same code. :class:`SessionRecorder` writes every event as one JSON
line, flushed as it happens, to append-only files (``tracking.jsonl``, ``spectra.jsonl``,
``classifications.jsonl``, ``markers.jsonl``) beside a ``session.json`` header (registration, probe
offset, spectral axis, robot model). A crash loses at most the event being written.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from sensorbot.guidance.openigtlink import (
    STATUS_NOT_READY,
    STATUS_OK,
    IgtlServer,
    MarkerPublisher,
    pack_status,
    pack_string,
    pack_transform,
)
from sensorbot.guidance.tracking import ProbeTracker
from sensorbot.paths import write_atomic

if TYPE_CHECKING:
    from sensorbot.guidance.live_view import LiveView

log = logging.getLogger(__name__)

STREAMS = ("tracking", "spectra", "classifications", "markers")


class SessionRecorder:
    """Append-only, line-flushed JSON records of one session in ``folder``."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._files: dict[str, TextIO] = {s: (self.folder / f"{s}.jsonl").open("a", encoding="utf-8") for s in STREAMS}
        self.counts = dict.fromkeys(STREAMS, 0)

    def header(self, data: dict[str, Any]) -> None:
        """Write (or rewrite, e.g. after registration) the session header."""
        write_atomic(self.folder / "session.json", json.dumps(data, indent=2, default=_plain))

    def write(self, stream: str, record: dict[str, Any]) -> None:
        file = self._files[stream]
        file.write(json.dumps(record, default=_plain) + "\n")
        file.flush()
        self.counts[stream] += 1

    def close(self) -> None:
        for file in self._files.values():
            file.close()


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot record {type(value).__name__}")


def read_stream(folder: Path | str, stream: str) -> Iterator[dict[str, Any]]:
    """Records of one stream; a last line cut short by a crash is skipped (and logged)."""
    path = Path(folder) / f"{stream}.jsonl"
    if not path.exists():
        return
    with path.open(encoding="utf-8") as file:
        for number, line in enumerate(file, 1):
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                log.warning("%s line %d is incomplete (crash while writing?); skipped", path, number)


def read_header(folder: Path | str) -> dict[str, Any]:
    return json.loads((Path(folder) / "session.json").read_text())


@dataclass(frozen=True)
class Classification:
    """One spectrum's class, confidence (%), every class probability, and the processed spectrum the
    classifier saw (on ``processed_wavenumbers``, cm⁻¹; None for a model that does not expose it)."""

    label: str
    confidence_percent: float
    probabilities: dict[str, float]
    processed_wavenumbers: np.ndarray | None = None
    processed: np.ndarray | None = None


class SpectrumClassifier:
    """Class and confidence (%) of raw spectra on their axis, from a SpectralModel or an MLflow pyfunc model.

    Spectra whose dark-corrected peak is below ``min_signal_counts`` are "no sample" (empty label):
    nothing in front of the probe, so no marker.
    """

    def __init__(self, model: Any, min_signal_counts: float = 200.0) -> None:
        self.model = model
        self.min_signal_counts = min_signal_counts

    def __call__(self, wavenumbers: np.ndarray, counts: np.ndarray) -> tuple[str, float]:
        result = self.classify(wavenumbers, counts)
        return result.label, result.confidence_percent

    def classify(self, wavenumbers: np.ndarray, counts: np.ndarray) -> Classification:
        """The full :class:`Classification` of one raw spectrum ``counts`` on ``wavenumbers``."""
        if float(np.max(counts)) < self.min_signal_counts:
            return Classification("", float("nan"), {})
        if hasattr(self.model, "predict") and hasattr(self.model, "wavenumbers"):
            prediction = self.model.predict(wavenumbers, counts[None])
            probabilities = dict(zip(prediction.classes.tolist(), prediction.probabilities[0].tolist(), strict=True))
            processed = None if prediction.preprocessed is None else prediction.preprocessed[0]
            return Classification(
                str(prediction.predicted[0]), float(prediction.confidence_percent[0]), probabilities,
                self.model.wavenumbers, processed,
            )  # fmt: skip
        from sensorbot.spectra.model_bundle import arrays_to_wide

        frame = self.model.predict(arrays_to_wide(wavenumbers, counts[None]))
        row = frame.iloc[0]
        probabilities = {str(c)[2:]: float(row[c]) for c in frame.columns if str(c).startswith("p_")}
        return Classification(str(row["predicted"]), float(row["confidence_percent"]), probabilities)


@dataclass(frozen=True)
class Marker:
    """A classification marker: class, confidence (%), tip position in image coordinates (mm)."""

    seq: int
    label: str
    confidence_percent: float
    position_mm: np.ndarray


class ScanPipeline:
    """Tracking updates and acquisitions in; TRANSFORMs, POINT markers and a STRING with the class and
    confidence per classification out to OpenIGTLink; everything recorded."""

    def __init__(
        self,
        tracker: ProbeTracker,
        classify: SpectrumClassifier,
        recorder: SessionRecorder | None = None,
        server: IgtlServer | None = None,
        markers: MarkerPublisher | None = None,
        device_name: str = "ProbeTipToImage",
        live: LiveView | None = None,
    ) -> None:
        self.tracker = tracker
        self.classify = classify
        self.recorder = recorder
        self.server = server
        self.markers = markers or MarkerPublisher(server)
        self.device_name = device_name
        self.live = live
        self._tracking_state = "tracking"
        # Per-sample (received, streamed) host times, s (one monotonic clock): latencies and their
        # percentiles are computed from these, never from a running aggregate.
        self.tracking_times_s: list[tuple[float, float]] = []
        self.marker_times_s: list[tuple[float, float]] = []
        self.placed: list[Marker] = []
        self._seq = 0

    def on_joints(self, joints: np.ndarray, device_time_s: float, host_time_s: float | None = None) -> np.ndarray:
        """One joint reading: record it, compute ``S_T_RP``, stream it; returns the 4×4 pose."""
        received = time.monotonic() if host_time_s is None else host_time_s
        pose = self.tracker.update(joints, device_time_s).matrix
        if self.recorder is not None:
            self.recorder.write(
                "tracking", {"host_time_s": received, "device_time_s": device_time_s, "joints": np.asarray(joints)}
            )
        latency = None
        if self.server is not None:
            self.server.send(pack_transform(self.device_name, pose))
            streamed = time.monotonic()
            self.tracking_times_s.append((received, streamed))
            latency = streamed - received
        if self.live is not None:
            self.live.pose(pose[:3, 3], device_time_s, latency)
        return pose

    def tracking_status(self, state: str, message: str = "") -> None:
        """Report a change of tracking state (``tracking``, ``lost``, ``reconnecting``): an OpenIGTLink
        STATUS when the probe is lost or found again, and the live view's status."""
        if state == self._tracking_state:
            return
        was_tracking, self._tracking_state = self._tracking_state == "tracking", state
        if self.server is not None and was_tracking != (state == "tracking"):
            code = STATUS_OK if state == "tracking" else STATUS_NOT_READY
            self.server.send(pack_status(self.device_name, code, "tracking" if state == "tracking" else "probe lost"))
        if self.live is not None:
            self.live.status(state, message)

    def on_spectrum(
        self,
        wavenumbers: np.ndarray,
        counts: np.ndarray,
        joints: np.ndarray,
        extra: dict[str, Any] | None = None,
        received_s: float | None = None,
        seq: int | None = None,
    ) -> Marker | None:
        """One dark-corrected acquisition taken at ``joints``: classify, place and stream a marker."""
        received = time.monotonic() if received_s is None else received_s
        seq = self._seq if seq is None else seq
        self._seq = seq + 1
        if self.recorder is not None:
            record = {"seq": seq, "host_time_s": received, "joints": np.asarray(joints), "counts": counts}
            self.recorder.write("spectra", {**record, **(extra or {})})
        result = self.classify.classify(wavenumbers, counts)
        label, confidence = result.label, result.confidence_percent
        if self.recorder is not None:
            self.recorder.write("classifications", {"seq": seq, "label": label, "confidence_percent": confidence})
        if not label:
            self._show_spectrum(seq, wavenumbers, counts, result, None)
            return None
        tip = self.tracker.tips(np.asarray(joints))[0]
        marker = Marker(seq, label, confidence, tip)
        self.markers.add(label, tip, name=f"{label}-{seq}")
        if self.server is not None:
            self.server.send(pack_string("Classification", f"{label} {confidence:.1f}%"))
        streamed = time.monotonic()
        self.marker_times_s.append((received, streamed))
        self._show_spectrum(seq, wavenumbers, counts, result, streamed - received)
        if self.live is not None:
            self.live.marker(seq, label, confidence, tip, self.markers.color(label))
        if self.recorder is not None:
            self.recorder.write("markers", {"seq": seq, "label": label, "position_mm": tip, **(extra or {})})
        self.placed.append(marker)
        return marker

    def _show_spectrum(
        self, seq: int, wavenumbers: np.ndarray, counts: np.ndarray, result: Classification, latency: float | None
    ) -> None:
        if self.live is not None:
            self.live.spectrum(
                seq, wavenumbers, counts, result.label, result.confidence_percent, result.probabilities,
                result.processed_wavenumbers, result.processed, latency,
            )  # fmt: skip


def latency_percentiles_ms(
    times_s: Sequence[tuple[float, float]] | np.ndarray, percentiles: Sequence[float] = (50, 99)
) -> dict[str, float]:
    """Latency percentiles (ms) from per-sample ``(received, sent)`` host times ``(n, 2)`` in s.

    Returns ``{"p50": ..., "p99": ..., "max": ...}`` (linear interpolation between order statistics,
    numpy's default); NaN for every entry when there are no samples. A sample sent before it was
    received means two clocks were mixed: that is refused rather than averaged in.
    """
    times = np.asarray(times_s, dtype=float).reshape(-1, 2)
    latency_ms = (times[:, 1] - times[:, 0]) * 1e3
    if np.any(latency_ms < 0):
        raise ValueError(f"{int(np.sum(latency_ms < 0))} samples were sent before they were received (mixed clocks)")
    keys = [f"p{q:g}" for q in percentiles] + ["max"]
    if latency_ms.size == 0:
        return dict.fromkeys(keys, float("nan"))
    values = [*np.percentile(latency_ms, list(percentiles)), latency_ms.max()]
    return {k: float(v) for k, v in zip(keys, values, strict=True)}


def latency_metrics(pipeline: ScanPipeline) -> dict[str, float]:
    """``tracking_latency_{p50,p99,max}_s`` and ``marker_latency_*_s`` of a pipeline's samples (metric
    durations are in seconds, like every ``_s`` metric)."""
    metrics = {}
    for stream, times in (("tracking", pipeline.tracking_times_s), ("marker", pipeline.marker_times_s)):
        metrics.update({f"{stream}_latency_{k}_s": v / 1e3 for k, v in latency_percentiles_ms(times).items()})
    return metrics
