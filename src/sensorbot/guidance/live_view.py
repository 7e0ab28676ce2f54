"""A live view of a guidance session in the browser (seed §4.4.5, Fig. 4.4): spectrum, class, probe, markers.

The seed's operators watched each new spectrum with its class and confidence while the probe moved,
next to the 3D scene. :class:`LiveView` serves one page (``sensorbot/data/live_view/``: HTML, a
small script and the vendored uPlot 1.6.32 from the npm registry, MIT licence beside it; no CDN,
so it works offline) and pushes the session's state to it by server-sent events:

* ``scene`` — the phantom's solids and fiducials (image coordinates, mm) and the class colours
  (the RGBA of the OpenIGTLink markers, so the page and 3D Slicer agree);
* ``pose`` — the probe tip (mm) and the OpenIGTLink send latency of the latest tracking update;
* ``spectrum`` — the latest raw spectrum (counts on the spectrometer's axis, cm⁻¹), the processed one
  the classifier saw (on the model's axis), the predicted class, its confidence (%) and every class
  probability;
* ``markers`` — every marker placed so far, coloured by class;
* ``status`` — tracking, stale (no pose for ``stale_after_s``), lost, reconnecting, ended;
* ``rates`` — tracking and spectrum rates (Hz), OpenIGTLink latencies (ms), clients and coalescing;
* ``control`` — the replay's position, speed and pause state (replays only).

The session loop must never wait for a browser: every ``publish`` only stores the latest value of
its key under a lock and, if no wake-up is pending yet, schedules one on the server's event loop.
Each client then gets the keys that changed since its last message, at most ``max_rate_hz`` messages
a second, so a slow client sees coalesced (newest) states instead of a backlog. Each key carries
``t`` (Unix time of its newest publish) and ``t0`` (of the oldest publish folded into the message),
so the page can measure how late it shows an update (``window.liveView.latencies``).

The server (Starlette on uvicorn, in a daemon thread) binds 127.0.0.1 by default.
"""

from __future__ import annotations

import asyncio
import base64
import collections
import contextlib
import dataclasses
import json
import logging
import math
import socket
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensorbot.paths import DATA_DIR
from sensorbot.registry import ConfigError

log = logging.getLogger(__name__)

ASSETS = DATA_DIR / "live_view"
STATES = ("waiting", "tracking", "stale", "lost", "reconnecting", "replay", "ended")


@dataclass(frozen=True)
class LiveViewSettings:
    """``task.live_view``: ``port`` (null: no live view, 0: any free port), ``host``, ``max_rate_hz``,
    ``wait_for_page_s`` (hold the session up to this long for a page to open; 0: start at once)."""

    port: int | None = None
    host: str = "127.0.0.1"
    max_rate_hz: float = 30.0
    wait_for_page_s: float = 0.0

    @classmethod
    def from_node(cls, node: Mapping[str, Any] | None, where: str = "task.live_view") -> LiveViewSettings:
        """Validate a config node; a bad key or value is a one-line error naming it."""
        items = dict(node or {})
        unknown = sorted(set(items) - {"port", "host", "max_rate_hz", "wait_for_page_s"})
        if unknown:
            raise ConfigError(f"{where}: unknown keys {unknown}; expected port, host, max_rate_hz, wait_for_page_s")
        port = items.get("port")
        if port is not None and (isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535):
            raise ConfigError(f"{where}.port: {port!r} is not a TCP port (0-65535, 0 = any free port, null = off)")
        host = items.get("host", cls.host)
        if not isinstance(host, str) or not host:
            raise ConfigError(f"{where}.host: {host!r} is not a host name or address")
        rate = items.get("max_rate_hz", cls.max_rate_hz)
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate > 0:
            raise ConfigError(f"{where}.max_rate_hz: {rate!r} must be a number > 0 (messages per second per page)")
        wait = items.get("wait_for_page_s", cls.wait_for_page_s)
        if isinstance(wait, bool) or not isinstance(wait, int | float) or not 0 <= wait < math.inf:
            raise ConfigError(f"{where}.wait_for_page_s: {wait!r} must be a number of seconds >= 0 (0 = do not wait)")
        return cls(port, host, float(rate), float(wait))

    @property
    def enabled(self) -> bool:
        return self.port is not None


@dataclass(eq=False)
class _Client:
    """One open page: the keys changed since its last message, with the time of their oldest change."""

    wake: asyncio.Event
    pending: dict[str, float] = field(default_factory=dict)
    last_sent: float = 0.0


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.size >= 16 and value.dtype.kind in "fiu":
        # Spectra go as little-endian float32 bytes: formatting thousands of floats as JSON text would
        # hold the GIL for milliseconds per message, time the tracking loop needs.
        return {"f32": base64.b64encode(value.astype("<f4").tobytes()).decode("ascii")}
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            return np.where(np.isfinite(value), value, None).tolist()
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot send {type(value).__name__} to the live view")


def _finite(value: float) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


class LiveView:
    """The live-view server and its thread-safe state; see the module docstring.

    Use as a context manager (or :meth:`start` / :meth:`stop`). ``on_control`` receives the page's
    control requests (``{"action": "step" | "play" | "pause", "speed": ...}``, replays only).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        max_rate_hz: float = 30.0,
        stale_after_s: float = 0.5,
        title: str = "guidance session",
        on_control: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        if max_rate_hz <= 0:
            raise ValueError(f"max_rate_hz must be > 0, got {max_rate_hz}")
        self.host = host
        self.port = port
        self.min_interval_s = 1.0 / max_rate_hz
        self.stale_after_s = stale_after_s
        self.title = title
        self.on_control = on_control
        self._lock = threading.Lock()
        self._latest: dict[str, dict[str, Any]] = {}
        self._changed: dict[str, float] = {}
        self._wake_pending = False
        self._idle_clients = 0
        self._markers: tuple[dict[str, Any], ...] = ()
        self._state = "waiting"
        self._last_pose_s = 0.0
        self._stale = False
        self._axes: tuple[Any, Any] = (None, None)
        self._tracking_latency_s: collections.deque[float] = collections.deque(maxlen=1000)
        self.published = collections.Counter[str]()
        self.messages_sent = 0
        self.clients_total = 0
        self._clients: set[_Client] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self._closing = False

    # ----------------------------------------------------------------------------------- lifecycle
    @classmethod
    def from_settings(cls, settings: LiveViewSettings, **kwargs: Any) -> LiveView | None:
        """A started live view for ``settings``, or None where it is off (``port: null``)."""
        if not settings.enabled:
            return None
        view = cls(settings.host, int(settings.port or 0), settings.max_rate_hz, **kwargs)
        return view.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    @property
    def n_clients(self) -> int:
        return len(self._clients)

    def wait_for_page(self, timeout_s: float) -> bool:
        """Block until a page holds the event stream open (True) or ``timeout_s`` passes (False).

        Only before a session starts: once it runs, nothing may wait for a browser."""
        deadline = time.monotonic() + timeout_s
        while not self._clients:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def start(self) -> LiveView:
        """Bind the port (a clear error if taken) and serve from a daemon thread."""
        import uvicorn

        try:
            sock = socket.create_server((self.host, self.port))
        except OSError as exc:
            raise ConfigError(
                f"task.live_view: cannot listen on {self.host}:{self.port} ({exc.strerror or exc}); "
                f"choose another task.live_view.port (0 = any free port)"
            ) from exc
        self.port = sock.getsockname()[1]
        config = uvicorn.Config(
            self._app(), log_level="warning", access_log=False, lifespan="off", timeout_graceful_shutdown=2
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._serve, args=(sock,), name="live-view", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 10.0
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the live view on {self.url} did not start")
            time.sleep(0.01)
        log.info("live view on %s", self.url)
        return self

    def _serve(self, sock: socket.socket) -> None:
        self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(self._loop)
        ticker = self._loop.create_task(self._ticker())
        self._loop.run_until_complete(self._server.serve(sockets=[sock]))
        ticker.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            self._loop.run_until_complete(ticker)
        self._loop.close()

    def stop(self, flush_s: float = 1.0) -> None:
        """Show the session as ended, let the pages take the last state (up to ``flush_s``), stop."""
        if self._server is None:
            return
        self.status("ended")
        deadline = time.monotonic() + flush_s
        while time.monotonic() < deadline:
            with self._lock:
                clients = list(self._clients)
                unsent = bool(self._changed)
            if not clients or not (unsent or any(c.pending for c in clients)):
                break
            time.sleep(0.02)
        self._closing = True
        self._notify()
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._server = None

    def __enter__(self) -> LiveView:
        return self if self._server is not None else self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------------ publishing (any thread)
    def _publish(self, key: str, payload: dict[str, Any]) -> None:
        now = time.time()
        payload["t"] = now
        with self._lock:
            self._latest[key] = payload
            self._changed.setdefault(key, now)
            self.published[key] += 1
            # Only a page idle on its event needs waking; the others collect changes when their interval ends.
            if self._wake_pending or not self._idle_clients:
                return
            self._wake_pending = True
        self._notify()

    def _notify(self) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed in between: nobody to tell
                loop.call_soon_threadsafe(self._wake)

    def scene(
        self,
        solids: Sequence[Mapping[str, Any]] = (),
        fiducials_mm: np.ndarray | Sequence[Sequence[float]] = (),
        colors: Mapping[str, Sequence[int]] | None = None,
        title: str | None = None,
    ) -> None:
        """The static scene: solids (``Phantom`` solids as dicts, mm), fiducials (mm), class colours (RGBA)."""
        self._publish(
            "scene",
            {
                "title": title or self.title,
                "solids": [dict(s) for s in solids],
                "fiducials_mm": np.asarray(fiducials_mm, dtype=float).reshape(-1, 3),
                "colors": {k: list(v) for k, v in (colors or {}).items()},
            },
        )

    def pose(self, tip_mm: np.ndarray, device_time_s: float, latency_s: float | None = None) -> None:
        """A new probe tip position (image coordinates, mm) and its OpenIGTLink send latency (s)."""
        self._last_pose_s = time.monotonic()
        if latency_s is not None:
            self._tracking_latency_s.append(latency_s)
        self._publish("pose", {"tip_mm": np.array(tip_mm[:3], dtype=float), "device_time_s": float(device_time_s)})
        if self._state == "waiting":
            self.status("tracking")

    def spectrum(
        self,
        seq: int,
        wavenumbers: np.ndarray,
        counts: np.ndarray,
        label: str,
        confidence_percent: float,
        probabilities: Mapping[str, float] | None = None,
        processed_wavenumbers: np.ndarray | None = None,
        processed: np.ndarray | None = None,
        latency_s: float | None = None,
    ) -> None:
        """A classified acquisition: raw counts on ``wavenumbers`` (cm⁻¹), processed spectrum, class, %.

        The arrays are handed over, not copied: the caller must not change them afterwards.
        """
        if wavenumbers is not self._axes[0] or processed_wavenumbers is not self._axes[1]:
            self._axes = (wavenumbers, processed_wavenumbers)
            self._publish("axes", {"raw_cm1": wavenumbers, "processed_cm1": processed_wavenumbers})
        self._publish(
            "spectrum",
            {
                "seq": int(seq),
                "raw": counts,
                "processed": processed,
                "label": label,
                "confidence_percent": _finite(confidence_percent),
                "probabilities": {k: _finite(v) for k, v in (probabilities or {}).items()},
                "latency_ms": None if latency_s is None else 1e3 * latency_s,
            },
        )

    def marker(self, seq: int, label: str, confidence_percent: float, position_mm: np.ndarray, color: Any) -> None:
        """A marker placed at ``position_mm`` (image coordinates), RGBA ``color`` (0–255) of its class."""
        item = {
            "seq": int(seq),
            "label": label,
            "confidence_percent": _finite(confidence_percent),
            "position_mm": np.asarray(position_mm, dtype=float).tolist(),
            "color": list(color),
        }
        with self._lock:
            self._markers = (*self._markers, item)
            markers = self._markers
        self._publish("markers", {"items": markers})

    def status(self, state: str, message: str = "") -> None:
        """The tracking status (one of :data:`STATES`) and a line of text."""
        if state not in STATES:
            raise ValueError(f"live view status {state!r}: expected one of {', '.join(STATES)}")
        self._state = state
        self._publish("status", {"state": state, "message": message})

    def control(self, **state: Any) -> None:
        """The replay's state (position, speed, paused) for the page's replay controls; merged into the last."""
        with self._lock:
            merged = {k: v for k, v in self._latest.get("control", {}).items() if k != "t"}
        self._publish("control", {**merged, **state})

    # ------------------------------------------------------------------------ server (event loop)
    def _drain(self) -> None:
        """Hand the changes published since the last drain to every page (event loop thread)."""
        with self._lock:
            changed, self._changed = self._changed, {}
            self._wake_pending = False
        for client in self._clients:
            for key, first in changed.items():
                client.pending.setdefault(key, first)

    def _wake(self) -> None:
        self._drain()
        for client in self._clients:
            client.wake.set()

    def _message(self, client: _Client) -> str:
        pending, client.pending = client.pending, {}
        with self._lock:
            payloads = {key: self._latest[key] for key in pending if key in self._latest}
        message = {key: {**payload, "t0": pending[key]} for key, payload in payloads.items()}
        return f"data: {json.dumps(message, default=_plain, allow_nan=False)}\n\n"

    async def _events(self, request: Any) -> Any:
        from starlette.responses import StreamingResponse

        client = _Client(asyncio.Event())
        opened = time.time()
        with self._lock:
            # The state so far, as of now: a page's lateness counts from when it opened.
            client.pending = dict.fromkeys(self._latest, opened)
            self._clients.add(client)
        self.clients_total += 1

        async def stream() -> Any:
            try:
                yield "retry: 1000\n\n"
                while not self._closing:
                    # Coalesce: changes arriving while this page waits out its interval join one message.
                    delay = client.last_sent + self.min_interval_s - time.monotonic()
                    if delay > 0:
                        await asyncio.sleep(delay)
                    # Idle first, then drain: a change published in between wakes this page.
                    client.wake.clear()
                    with self._lock:
                        self._idle_clients += 1
                    try:
                        self._drain()
                        if not client.pending:
                            await client.wake.wait()
                            continue
                    finally:
                        with self._lock:
                            self._idle_clients -= 1
                    yield self._message(client)
                    client.last_sent = time.monotonic()
                    self.messages_sent += 1
            finally:
                with self._lock:
                    self._clients.discard(client)

        headers = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
        return StreamingResponse(stream(), media_type="text/event-stream", headers=headers)

    async def _ticker(self) -> None:
        """Twice a second: rates over the last second, and a stale pose flagged."""
        history: collections.deque[tuple[float, int, int]] = collections.deque(maxlen=8)
        while not self._closing:
            now = time.monotonic()
            history.append((now, self.published["pose"], self.published["spectrum"]))
            t_old, poses_old, spectra_old = history[0] if len(history) < 3 else history[-3]
            span = now - t_old
            latencies = np.asarray(self._tracking_latency_s) * 1e3
            stale = self._state == "tracking" and now - self._last_pose_s > self.stale_after_s
            if stale != self._stale:
                self._stale = stale
                self._publish("stale", {"stale": stale, "after_s": self.stale_after_s})
            self._publish(
                "rates",
                {
                    "tracking_rate_hz": (history[-1][1] - poses_old) / span if span > 0 else None,
                    "spectra_rate_hz": (history[-1][2] - spectra_old) / span if span > 0 else None,
                    "igtl_latency_p50_ms": float(np.percentile(latencies, 50)) if latencies.size else None,
                    "igtl_latency_p99_ms": float(np.percentile(latencies, 99)) if latencies.size else None,
                    "clients": len(self._clients),
                    "published": int(sum(self.published.values())),
                    "messages_sent": self.messages_sent,
                },
            )
            await asyncio.sleep(0.5)

    def _app(self) -> Any:
        from starlette.applications import Starlette
        from starlette.responses import FileResponse, JSONResponse, Response
        from starlette.routing import Mount, Route
        from starlette.staticfiles import StaticFiles

        async def index(request: Any) -> Any:
            return FileResponse(ASSETS / "index.html", headers={"Cache-Control": "no-cache"})

        async def state(request: Any) -> Any:
            with self._lock:
                latest = dict(self._latest)
            return Response(json.dumps(latest, default=_plain), media_type="application/json")

        async def control(request: Any) -> Any:
            if self.on_control is None:
                return JSONResponse({"error": "this session has no replay controls"}, status_code=409)
            try:
                command = await request.json()
                self.on_control(dict(command))
            except (ValueError, TypeError) as exc:
                return JSONResponse({"error": str(exc)}, status_code=400)
            return JSONResponse({"ok": True})

        routes = [
            Route("/", index),
            Route("/events", self._events),
            Route("/state", state),
            Route("/control", control, methods=["POST"]),
            Mount("/static", StaticFiles(directory=ASSETS), name="static"),
        ]
        return Starlette(routes=routes)


@contextlib.contextmanager
def open_live_view(
    settings: LiveViewSettings, title: str, stale_after_s: float = 0.5, **kwargs: Any
) -> Iterator[LiveView | None]:
    """A started :class:`LiveView` for ``settings`` (stopped on exit), or None where it is off."""
    view = LiveView.from_settings(settings, title=title, stale_after_s=stale_after_s, **kwargs)
    try:
        if view is not None and settings.wait_for_page_s > 0:
            log.info("waiting up to %g s for a page on %s", settings.wait_for_page_s, view.url)
            if not view.wait_for_page(settings.wait_for_page_s):
                log.warning("no page opened %s within %g s; starting without one", view.url, settings.wait_for_page_s)
        yield view
    finally:
        if view is not None:
            view.stop()


def show_scene(
    view: LiveView | None,
    markers: Any,
    classes: Sequence[str] = (),
    phantom: Any = None,
    fiducials_mm: Any = None,
) -> None:
    """Publish the phantom (or just fiducials) and each class's marker colour (``markers``: the session's
    :class:`~sensorbot.guidance.openigtlink.MarkerPublisher`, so the page and Slicer agree)."""
    if view is None:
        return
    # The phantom's materials first: the palette repeats after a few colours, and these must differ.
    materials = list(phantom.materials) if phantom is not None else []
    names = [*materials, *sorted(set(classes) - set(materials))]
    solids = [dataclasses.asdict(s) for s in phantom.solids] if phantom is not None else []
    fiducials = phantom.fiducials_mm if phantom is not None else (fiducials_mm if fiducials_mm is not None else ())
    view.scene(solids, fiducials, {name: markers.color(name) for name in names})


def live_view_metrics(view: LiveView | None) -> dict[str, float]:
    """Pages opened, messages sent and updates published by a session's live view (none when off)."""
    if view is None:
        return {}
    return {
        "live_view_pages_opened": float(view.clients_total),
        "live_view_messages_sent": float(view.messages_sent),
        "live_view_updates_published": float(sum(view.published.values())),
    }
