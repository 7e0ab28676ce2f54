"""The live view's server (issue 15): settings, local assets, full state for a new page, coalescing for a
page that does not read, replay pacing. The browser tests are in test_live_view_browser.py."""

from __future__ import annotations

import json
import re
import socket
import threading
import time
import urllib.request

import numpy as np
import pytest

from sensorbot.guidance.live_view import ASSETS, LiveView, LiveViewSettings, show_scene
from sensorbot.guidance.openigtlink import MarkerPublisher
from sensorbot.guidance.phantom import Phantom
from sensorbot.guidance.replay_control import ReplayControl
from sensorbot.registry import ConfigError


@pytest.mark.parametrize(
    ("node", "named"),
    [
        ({"port": "eighty"}, "task.live_view.port"),
        ({"port": 70000}, "task.live_view.port"),
        ({"port": True}, "task.live_view.port"),
        ({"port": 0, "max_rate_hz": 0}, "task.live_view.max_rate_hz"),
        ({"port": 0, "host": ""}, "task.live_view.host"),
        ({"port": 0, "colour": "red"}, "colour"),
        ({"port": 0, "wait_for_page_s": -1}, "task.live_view.wait_for_page_s"),
        ({"port": 0, "wait_for_page_s": "a while"}, "task.live_view.wait_for_page_s"),
    ],
)
def test_bad_settings_are_one_line_errors_naming_the_key(node, named):
    with pytest.raises(ConfigError, match=re.escape(named)):
        LiveViewSettings.from_node(node)


def test_settings_default_to_off_and_to_this_machine_only():
    off = LiveViewSettings.from_node(None)
    assert not off.enabled and LiveView.from_settings(off) is None
    on = LiveViewSettings.from_node({"port": 0})
    assert on.enabled and on.host == "127.0.0.1"


def test_a_taken_port_is_a_clear_error():
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        with pytest.raises(ConfigError, match=f"127.0.0.1:{port}.*task.live_view.port"):
            LiveView(port=port).start()


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.read()


def test_the_page_and_every_asset_it_loads_come_from_the_package():
    with LiveView(port=0) as view:
        html = _get(view.url).decode()
        assets = re.findall(r'(?:src|href)="([^"]+)"', html)
        assert "/static/uPlot.iife.min.js" in assets and "/static/live_view.js" in assets
        for asset in assets:
            if asset.startswith("data:"):
                continue
            assert asset.startswith("/static/"), asset
            assert _get(view.url + asset.lstrip("/")) == (ASSETS / asset.removeprefix("/static/")).read_bytes()
    page_code = html + (ASSETS / "live_view.js").read_text()
    assert "http://" not in page_code and "https://" not in page_code  # nothing fetched from elsewhere
    assert "MIT License" in (ASSETS / "uPlot.LICENSE").read_text()


class _Events:
    """A raw server-sent-events reader: the decoded ``data:`` messages of one connection."""

    def __init__(self, url: str) -> None:
        host, port = url.split("//")[1].rstrip("/").split(":")
        self.sock = socket.create_connection((host, int(port)))
        self.sock.sendall(f"GET /events HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        self.buffer = b""

    def messages(self, until, timeout_s: float = 20.0) -> list[dict]:
        """Read until ``until(messages)`` holds (or fail after ``timeout_s``)."""
        self.sock.settimeout(timeout_s)
        out: list[dict] = []
        while True:
            while b"\n\n" in self.buffer:
                block, self.buffer = self.buffer.split(b"\n\n", 1)
                for line in block.split(b"\n"):
                    if line.startswith(b"data: "):
                        out.append(json.loads(line[6:]))
                if out and until(out):
                    return out
            chunk = self.sock.recv(1 << 20)
            assert chunk, "the server closed the stream"
            # Chunked transfer encoding: drop the chunk-size lines between the event blocks.
            self.buffer += re.sub(rb"\r\n[0-9a-f]+\r\n", b"", chunk)

    def close(self) -> None:
        self.sock.close()


def _phantom() -> Phantom:
    node = {
        "objects": [{"name": "ball", "shape": "sphere", "center_mm": [0, 0, 0], "radius_mm": 10, "material": "PS"}],
        "fiducials_mm": [[30, 0, 0], [0, 30, 0], [0, 0, 30]],
    }
    return Phantom.from_node(node)


def test_a_page_opened_later_gets_the_whole_state_and_closing_it_leaves_the_session_alone():
    publisher = MarkerPublisher(None)
    with LiveView(port=0) as view:
        show_scene(view, publisher, ["PC", "PS"], _phantom())
        w = np.linspace(200.0, 3200.0, 100)
        view.spectrum(0, w, np.full(100, 500.0), "PS", 91.5, {"PC": 0.085, "PS": 0.915}, w, np.zeros(100))
        for seq in range(3):
            view.marker(seq, "PS", 91.5, np.array([seq, 0.0, 0.0]), publisher.color("PS"))
        first = _Events(view.url)
        state = first.messages(lambda m: "markers" in m[0])[0]
        assert len(state["markers"]["items"]) == 3 and state["spectrum"]["label"] == "PS"
        assert state["spectrum"]["confidence_percent"] == 91.5
        assert state["scene"]["colors"] == {"PC": list(publisher.color("PC")), "PS": list(publisher.color("PS"))}
        assert state["scene"]["solids"][0]["material"] == "PS"
        first.close()
        view.marker(3, "PC", 80.0, np.array([5.0, 5.0, 0.0]), publisher.color("PC"))
        again = _Events(view.url)
        state = again.messages(lambda m: len(m[0].get("markers", {}).get("items", [])) == 4)[0]
        assert [m["label"] for m in state["markers"]["items"]] == ["PS", "PS", "PS", "PC"]
        assert state["markers"]["items"][3]["color"] == list(publisher.color("PC"))
        again.close()
        assert view.clients_total == 2


def test_a_session_held_for_a_page_starts_when_one_opens_or_when_the_wait_runs_out():
    from sensorbot.guidance.live_view import open_live_view

    started = time.monotonic()
    with open_live_view(LiveViewSettings(port=0, wait_for_page_s=0.3), "nobody watches") as view:
        assert view.n_clients == 0
    assert 0.3 <= time.monotonic() - started < 5.0

    settings = LiveViewSettings(port=0, wait_for_page_s=60.0)
    view = LiveView.from_settings(settings)
    opened: list[_Events] = []
    opener = threading.Timer(0.2, lambda: opened.append(_Events(view.url)))
    opener.start()
    try:
        assert view.wait_for_page(60.0) and view.n_clients == 1
    finally:
        opener.join()
        opened[0].close()
        view.stop()


def test_publishing_never_waits_for_a_page_that_does_not_read():
    n = 20000
    with LiveView(port=0, max_rate_hz=50) as view:
        stalled = _Events(view.url)  # connected, never read while the session publishes
        big = np.random.default_rng(0).normal(size=4000)
        axis = np.arange(4000.0)
        done = threading.Event()

        def session() -> None:
            for i in range(n):
                view.pose(np.array([float(i), 0.0, 0.0]), i * 0.002)
                if i % 20 == 0:
                    view.spectrum(i, axis, big, "PS", 90.0, {"PS": 0.9}, axis, big)
            done.set()

        thread = threading.Thread(target=session)
        thread.start()
        # Tens of megabytes were published: without coalescing the stalled socket would block.
        assert done.wait(120), "the session's publishing blocked on a page that does not read"
        messages = stalled.messages(lambda m: m[-1].get("pose", {}).get("tip_mm", [0])[0] == n - 1)
        stalled.close()
    assert view.published["pose"] == n
    assert view.messages_sent < n / 10  # newer states replaced older ones instead of queueing
    # The first message is the state as of the page's opening (its lateness counts from then, so its t0 may
    # follow a pose published while the page connected); every later one counts from the first unsent change.
    poses = [m["pose"] for m in messages[1:] if "pose" in m]
    assert poses and all(p["t0"] <= p["t"] for p in poses)
    assert poses[-1]["device_time_s"] == pytest.approx((n - 1) * 0.002)


def _play(control: ReplayControl, events: list[tuple[float, bool]], played: list[int]) -> threading.Thread:
    def run() -> None:
        for i, (stamp, spectrum) in enumerate(events):
            control.wait(stamp)
            played.append(i)
            control.done(spectrum)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _eventually(condition, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        time.sleep(0.01)


def test_a_stepped_replay_plays_up_to_each_next_spectrum_then_waits():
    events = [(0.0, False), (0.1, False), (0.2, True), (0.3, False), (0.4, True), (0.5, False)]
    changes: list[dict] = []
    control = ReplayControl(speed=1.0, paused=True, on_change=changes.append)
    played: list[int] = []
    thread = _play(control, events, played)
    time.sleep(0.2)
    assert played == []
    control.command({"action": "step"})
    _eventually(lambda: len(played) == 3)
    time.sleep(0.2)
    assert played == [0, 1, 2]  # up to and including the first spectrum, then paused
    control.command({"action": "step"})
    _eventually(lambda: len(played) == 5)
    control.command({"action": "speed", "speed": None})
    control.command({"action": "play"})
    thread.join(10)
    assert played == list(range(6))
    assert changes[-1] == {"speed": None, "paused": False, "steps_pending": 0}


def test_a_paced_replay_takes_the_recorded_time_over_the_speed():
    control = ReplayControl(speed=2.0)
    played: list[int] = []
    start = time.monotonic()
    _play(control, [(10.0, False), (10.5, True), (11.0, False)], played).join(20)
    assert played == [0, 1, 2]
    assert time.monotonic() - start >= 0.5 - 0.01  # 1 s recorded at 2x


@pytest.mark.parametrize(
    ("command", "message"),
    [({"action": "rewind"}, "replay action 'rewind'"), ({"action": "speed", "speed": 0}, "replay speed: 0")],
)
def test_bad_replay_commands_are_refused(command, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ReplayControl().command(command)


def test_tracking_status_goes_to_slicer_on_loss_and_recovery_and_to_the_page_on_every_change():
    from sensorbot.guidance.openigtlink import (
        STATUS_NOT_READY,
        STATUS_OK,
        IgtlServer,
        MessageReader,
        decode_status,
    )
    from sensorbot.guidance.scan_session import ScanPipeline

    with IgtlServer(port=0) as server, LiveView(port=0) as view:
        slicer = socket.create_connection(("127.0.0.1", server.port))
        assert server.wait_for_clients(1)
        pipeline = ScanPipeline(tracker=None, classify=None, server=server, live=view)
        pages: list[dict] = []
        page = _Events(view.url)
        for state in ("lost", "reconnecting", "lost", "tracking"):
            pipeline.tracking_status(state, f"arm {state}")
            pages += page.messages(lambda m: m[-1].get("status", {}).get("state") == state)  # noqa: B023
        page.close()
        slicer.settimeout(10)
        reader, statuses = MessageReader(), []
        while len(statuses) < 2:
            statuses += [decode_status(m.body) for m in reader.feed(slicer.recv(65536)) if m.type == "STATUS"]
        slicer.close()
    # Slicer hears of the loss once and of the recovery once; the page sees each state with its text.
    assert [(code, text) for code, _, _, text in statuses] == [
        (STATUS_NOT_READY, "probe lost"),
        (STATUS_OK, "tracking"),
    ]
    shown = [m["status"] for m in pages if "status" in m]
    assert [s["state"] for s in shown][-4:] == ["lost", "reconnecting", "lost", "tracking"]
    assert shown[-3]["message"] == "arm reconnecting"


def test_a_stepped_replay_without_a_live_view_is_refused_before_it_runs():
    from sensorbot.experiments.guidance_replay import GuidanceReplay

    with pytest.raises(ConfigError, match="task.step.*task.live_view.port"):
        GuidanceReplay(session="somewhere", step=True)
