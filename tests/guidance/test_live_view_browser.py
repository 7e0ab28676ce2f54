"""The live view in headless Chromium (issue 15): a phantom scan's spectra, classes, confidences and
class-coloured markers; a lost arm shown within 1 s; a page closed and reopened mid-session; a replay
stepped from the page, with screenshots that change when the data change."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.conftest import REPO
from tests.services import free_port, headless_chromium

pytestmark = pytest.mark.slow

ARTIFACTS = REPO / "runs" / "test-artifacts"
TARGETS = (
    "task.plan={kind: targets, targets_mm: [[-25,-20,0],[-20,-25,5],[25,-20,0],[30,-15,-5],"
    "[-25,22,0],[-20,20,5],[25,22,0],[28,20,-5],[0,0,0],[0,40,0]]}"
)
STATE = "() => window.liveView"


@dataclass
class LiveRun:
    """An app run watched in the browser: what the app left and what the page showed."""

    returncode: int
    output: str
    output_dir: Path
    metrics: dict[str, float]
    page: dict[str, Any] = field(default_factory=dict)
    first_page: dict[str, Any] = field(default_factory=dict)
    outside_requests: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)


def _wait_for_server(url: str, proc: subprocess.Popen, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            urllib.request.urlopen(url, timeout=2).close()
            return
        except OSError:
            if proc.poll() is not None:
                raise AssertionError(f"the app exited ({proc.returncode}) before its live view started") from None
            assert time.monotonic() < deadline, "the live view did not start"
            time.sleep(0.1)


def _open(browser: Any, url: str, outside: list[str], errors: list[str]) -> Any:
    page = browser.new_page(viewport={"width": 1400, "height": 1100})
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # The page must work offline: any request that leaves this server is refused and noted.
    page.route(
        "**/*",
        lambda route: route.continue_() if route.request.url.startswith(url) else (
            outside.append(route.request.url), route.abort()
        ),
    )  # fmt: skip
    page.goto(url)
    return page


def _watch(tmp_path: Path, overrides: list[str], reopen: bool) -> LiveRun:
    """Run the app with the live view on; watch it (closing and reopening the page once if ``reopen``)."""
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    out = tmp_path / "out"
    args = [
        sys.executable, "-m", "sensorbot.app", *overrides, "task.igtl_port=0", f"task.live_view.port={port}",
        "task.live_view.wait_for_page_s=300",
        f"tracking.root={tmp_path / 'runs'}", f"hydra.run.dir={out}",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "HYDRA_FULL_ERROR": "0"}
    outside: list[str] = []
    errors: list[str] = []
    first: dict[str, Any] = {}
    with headless_chromium() as browser:
        proc = subprocess.Popen(args, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        output: list[str] = []
        reader = threading.Thread(target=lambda: output.extend(proc.stdout), daemon=True)
        reader.start()
        try:
            _wait_for_server(url, proc)
            page = _open(browser, url, outside, errors)
            if reopen:
                page.wait_for_function("() => window.liveView.history.length >= 1", timeout=300_000)
                first = page.evaluate("() => ({history: window.liveView.history})")
                page.close()
                page = _open(browser, url, outside, errors)
            page.wait_for_function("() => window.liveView.state === 'ended'", timeout=300_000)
            page.wait_for_timeout(300)  # the frame that draws the final state
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / f"live_view_{overrides[0].split('=')[1]}.png"))
            shown = page.evaluate(
                """() => {
                const live = window.liveView, c = live.current, top = live.charts.top;
                // The colour drawn at each marker's centre in the top view (canvas pixels).
                const ctx = top.ctx;
                const drawn = c.markers.map((m) => {
                    const x = Math.round(top.valToPos(m.position_mm[0], "x", true));
                    const y = Math.round(top.valToPos(m.position_mm[1], "y", true));
                    return Array.from(ctx.getImageData(x, y, 1, 1).data);
                });
                return {
                    history: live.history, statusChanges: live.statusChanges, state: live.state,
                    label: document.getElementById("label").textContent,
                    confidence: document.getElementById("confidence").textContent,
                    raw: live.charts.raw ? live.charts.raw.data[1] : null,
                    markers: c.markers, colors: c.scene.colors, drawn: drawn, trail: c.trail,
                };
            }"""
            )
            page.close()
        finally:
            returncode = proc.wait(timeout=600)
            reader.join(10)
    metrics_file = out / "metrics.json"
    metrics = json.loads(metrics_file.read_text()) if metrics_file.exists() else {}
    return LiveRun(returncode, "".join(output), out, metrics, shown, first, outside, errors)


def _records(folder: Path, stream: str) -> list[dict]:
    return [json.loads(line) for line in (folder / f"{stream}.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def phantom_scan(tmp_path_factory: pytest.TempPathFactory) -> LiveRun:
    overrides = ["experiment=guidance_phantom", "task.ar=null", TARGETS]
    run = _watch(tmp_path_factory.mktemp("live_phantom"), overrides, reopen=True)
    assert run.returncode == 0, run.output[-3000:]
    return run


def test_the_page_shows_each_scan_spectrum_class_confidence_and_coloured_markers(phantom_scan):
    session = phantom_scan.output_dir / "session"
    classified = {r["seq"]: r for r in _records(session, "classifications")}
    spectra = _records(session, "spectra")
    shown = phantom_scan.page
    assert phantom_scan.outside_requests == [] and phantom_scan.page_errors == []
    # Every spectrum the page drew carries the recorded class and confidence; the last one is the last scan.
    assert shown["history"] and shown["history"][-1]["seq"] == spectra[-1]["seq"]
    for item in shown["history"]:
        recorded = classified[item["seq"]]
        assert item["label"] == recorded["label"]
        if recorded["label"]:
            assert item["confidence_percent"] == pytest.approx(recorded["confidence_percent"])
    last = classified[spectra[-1]["seq"]]
    assert shown["label"] == (last["label"] or "no sample")
    assert shown["confidence"] == (f"{last['confidence_percent']:.1f} %" if last["label"] else "–")
    np.testing.assert_allclose(shown["raw"], spectra[-1]["counts"], rtol=1e-6)  # sent as float32
    # Every marker, drawn in its class's colour (the RGBA sent to Slicer).
    recorded_markers = _records(session, "markers")
    assert [m["seq"] for m in shown["markers"]] == [m["seq"] for m in recorded_markers]
    assert len(recorded_markers) == phantom_scan.metrics["n_markers"] == 8
    placed = {m["label"] for m in shown["markers"]}
    assert len(placed) == 4 and len({tuple(shown["colors"][label]) for label in placed}) == 4  # one colour per class
    tip = np.asarray(shown["trail"][-1])
    checked = 0
    for marker, pixel in zip(shown["markers"], shown["drawn"], strict=True):
        assert marker["color"] == shown["colors"][marker["label"]]
        if np.linalg.norm(np.asarray(marker["position_mm"])[:2] - tip[:2]) > 4.0:  # not under the probe tip
            np.testing.assert_allclose(pixel[:3], marker["color"][:3], atol=3)
            checked += 1
    assert checked >= 6


def test_closing_and_reopening_the_page_leaves_the_session_and_its_recording_intact(phantom_scan):
    m = phantom_scan.metrics
    assert phantom_scan.first_page["history"]  # the first page saw spectra before it was closed
    assert m["live_view_pages_opened"] >= 2
    assert m["n_markers"] == 8 and m["marker_accuracy"] >= 0.95 and m["marker_position_error_max_mm"] < 1.0
    session = phantom_scan.output_dir / "session"
    tracking = _records(session, "tracking")
    assert len(tracking) == m["recorded_tracking_samples_realtime"]
    assert len(_records(session, "spectra")) == len(_records(session, "classifications")) == m["n_targets"]
    # The reopened page got the markers placed before it opened as well as the later ones.
    assert len(phantom_scan.page["markers"]) == 8


def test_a_lost_arm_shows_lost_within_a_second(tmp_path):
    faults = "task.arm_faults=[{kind: disconnect, at: [1000], down_s: 1.0}]"
    run = _watch(tmp_path, ["experiment=guidance_session", "task.trigger=scripted", faults], reopen=False)
    assert run.returncode == 0, run.output[-3000:]
    assert run.page_errors == []
    assert run.metrics["arm_reconnects"] == 1 and run.metrics["tracking_lost_events_realtime"] >= 1
    changes = run.page["statusChanges"]
    lost = [c for c in changes if c["state"] in ("lost", "reconnecting")]
    assert lost, changes
    assert "lost" in lost[0]["text"]
    assert lost[0]["lastPoseAt"] is not None and lost[0]["at"] - lost[0]["lastPoseAt"] <= 1.0
    later = [c["state"] for c in changes if c["at"] > lost[0]["at"]]
    assert "tracking" in later  # and tracking again once the arm is back


def test_a_replay_stepped_from_the_page_changes_its_screenshot_only_when_the_data_change(phantom_scan, tmp_path):
    from omegaconf import OmegaConf

    from sensorbot.experiments.base import RunContext
    from sensorbot.registry import EXPERIMENT, build

    session = phantom_scan.output_dir / "session"
    classified = _records(session, "classifications")
    port = free_port()
    node = {"name": "guidance_replay", "session": str(session), "step": True, "live_view": {"port": port}}
    ctx = RunContext(cfg=OmegaConf.create({"task": node}), output_dir=tmp_path / "replay")
    result: dict[str, Any] = {}
    replay = threading.Thread(target=lambda: result.update(build(EXPERIMENT, node).run(ctx)), daemon=True)
    replay.start()
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 120
    while True:
        try:
            urllib.request.urlopen(url, timeout=2).close()
            break
        except OSError:
            assert time.monotonic() < deadline and replay.is_alive(), "the replay's live view did not start"
            time.sleep(0.1)
    outside: list[str] = []
    errors: list[str] = []
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with headless_chromium() as browser:
        page = _open(browser, url, outside, errors)
        page.wait_for_function("() => !document.getElementById('replay').hidden", timeout=60_000)
        shots = []
        for step in (1, 2):
            page.click("#step")
            page.wait_for_function(f"() => window.liveView.history.length === {step}", timeout=60_000)
            position = "document.getElementById('replay-position').textContent"
            page.wait_for_function(f"() => {position}.includes('spectrum {step} of')")
            page.wait_for_timeout(300)
            shown = page.evaluate(STATE + ".history")
            assert shown[-1]["label"] == classified[step - 1]["label"]
            path = ARTIFACTS / f"live_view_replay_step{step}.png"
            page.screenshot(path=str(path))
            spectrum = page.locator("section.spectrum").screenshot()
            # Nothing new arrives while paused: the same data draw the same picture.
            page.wait_for_timeout(300)
            assert page.locator("section.spectrum").screenshot() == spectrum
            shots.append((path.read_bytes(), spectrum))
        assert shots[0][0] != shots[1][0] and shots[0][1] != shots[1][1]
        assert all(len(full) > 20_000 for full, _ in shots)
        page.select_option("#speed", "max")
        page.click("#play")
        # The page's requests pass through the route handler of _open, which runs only inside a Playwright
        # call: wait on Playwright's clock, or the Play request can sit in the handler for the whole wait.
        deadline = time.monotonic() + 300
        while replay.is_alive() and time.monotonic() < deadline:
            page.wait_for_timeout(200)
        page.close()
    assert not replay.is_alive()
    assert outside == [] and errors == []
    assert result["replay_label_mismatches"] == 0 and result["replayed_markers"] == 8
