"""Run lifecycle: which process owns a run, ending runs on SIGTERM/SIGINT, closing runs whose process died.

Every run sensorbot creates carries the host, pid and process start time of the process that owns
it (:func:`process_tags`). SIGTERM and SIGINT in a sensorbot process record the reason and unwind
the process (``SystemExit``); every run it then ends that is not FINISHED ends ``KILLED`` with the
tag ``sensorbot.killed`` saying why (see :meth:`sensorbot.tracking.run.Tracker.end`). A process that
cannot unwind (``kill -9``, a crash, power loss) leaves its runs RUNNING: each start of sensorbot
whose config passes its checks calls :func:`close_stale_runs` before it creates a run, which ends every
RUNNING run of this host whose process is gone as ``KILLED`` with a tag saying so.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

HOST_TAG = "sensorbot.host"
PID_TAG = "sensorbot.pid"
PROCESS_START_TAG = "sensorbot.process_start"
KILLED_TAG = "sensorbot.killed"
ERROR_TAG = "sensorbot.error"

_termination: str | None = None
_unwinding = False
_deferring = 0
_pending: int | None = None
_open_runs = 0


def _process_start(pid: int) -> str:
    """The kernel's start time of ``pid`` (clock ticks since boot), '' where /proc does not tell.

    Read from /proc by hand: a pid alone is reused by the kernel, pid + start time is not, and
    psutil is not a dependency.
    """
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[1].split()[19]


def process_tags() -> dict[str, str]:
    """The tags that tie a run to this process."""
    pid = os.getpid()
    return {HOST_TAG: socket.gethostname(), PID_TAG: str(pid), PROCESS_START_TAG: _process_start(pid)}


def process_alive(pid: int, start: str) -> bool:
    """Whether the process ``pid`` that started at ``start`` (see :func:`process_tags`) still runs."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    now = _process_start(pid)
    if not start or not now:
        return True
    if now != start:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def termination_reason() -> str | None:
    """Why this process is being stopped (a signal), or ``None``."""
    return _termination


def _on_signal(signum: int, frame: Any) -> None:
    global _termination, _pending
    if _unwinding or _pending is not None:
        return  # already unwinding: a second Ctrl-C must not interrupt the cleanup
    if _termination is None:
        _termination = f"{signal.Signals(signum).name} received by process {os.getpid()} on {socket.gethostname()}"
    if _deferring:
        _pending = signum
        return
    _unwind(signum)


def _unwind(signum: int) -> None:
    global _unwinding
    _unwinding = True
    log.error("sensorbot: %s; ending the open MLflow runs as KILLED", _termination)
    raise SystemExit(128 + signum)


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold the unwinding of SIGTERM/SIGINT until the enclosed store write is over.

    A ``SystemExit`` raised inside SQLAlchemy can strand a connection that holds SQLite's write lock,
    and the KILLED tag written next would then wait on this very process until it gave up.
    """
    global _deferring, _pending
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending is not None:
            signum, _pending = _pending, None
            _unwind(signum)


def note_run(opened: bool) -> None:
    """Count the runs this process has open (a run started, or ended), for :func:`watch_parent`."""
    global _open_runs
    _open_runs += 1 if opened else -1


def watch_parent(parent_pid: int, poll_s: float = 0.5, grace_s: float = 60.0) -> None:
    """In a worker process: when ``parent_pid`` (the launching process) dies, stop this worker too.

    A worker outliving a ``kill -9`` of its sweep would keep running its job, unseen, with its run
    RUNNING. The watcher records the reason and signals SIGTERM to the main thread, so the job's run
    ends KILLED saying the launcher died. The worker's loop catches the job's ``SystemExit`` and would
    wait for a next job that never comes, so once no run is open (at most ``grace_s`` later) the
    watcher ends the process itself.
    """

    def watch() -> None:
        global _termination
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        _termination = f"the launching process {parent_pid} died; worker {os.getpid()} stopped"
        # to the main thread: a signal to the process may land on this thread, and then a main thread
        # blocked in a read (an idle worker waiting for its next job) would never run the handler
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        while (_open_runs > 0 or _deferring) and time.monotonic() < deadline:
            time.sleep(0.1)
        os._exit(128 + signal.SIGTERM)

    threading.Thread(target=watch, name="sensorbot-parent-watch", daemon=True).start()


_previous_excepthook = threading.__excepthook__


def _quiet_pool_teardown(args: threading.ExceptHookArgs) -> None:
    """Keep loky's teardown race out of a stopped sweep's output; any other thread error as usual.

    When a signal stops a joblib sweep, joblib shuts its loky executor down with ``kill_workers``:
    the manager thread drops the pending work items and then reads a queued id of one of them
    (loky 3.6 ``add_call_item_to_queue``), and its ``KeyError`` would print a traceback under the
    one-line KILLED notice. The executor is being discarded, so nothing is lost by it.
    """
    teardown = (
        _termination is not None
        and args.thread is not None
        and args.thread.name == "ExecutorManagerThread"
        and args.exc_type is KeyError
    )
    if teardown:
        log.debug("joblib's executor thread stopped during the shutdown: KeyError %s", args.exc_value)
        return
    _previous_excepthook(args)


def install_signal_handlers() -> None:
    """End this process's runs as KILLED on SIGTERM/SIGINT (only the main thread can own handlers)."""
    global _previous_excepthook
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _on_signal)
    if threading.excepthook is not _quiet_pool_teardown:
        _previous_excepthook, threading.excepthook = threading.excepthook, _quiet_pool_teardown


def close_stale_runs(uri: str) -> list[str]:
    """End as KILLED every RUNNING run of this host in the store at ``uri`` whose process is gone.

    Runs of other hosts are left alone (their processes cannot be checked from here), as are runs
    without a pid tag. Returns the ids of the runs closed.
    """
    from mlflow import MlflowClient
    from mlflow.entities import ViewType

    client = MlflowClient(uri)
    host = socket.gethostname()
    ids = [e.experiment_id for e in client.search_experiments(view_type=ViewType.ACTIVE_ONLY)]
    if not ids:
        return []
    running = client.search_runs(
        ids, filter_string=f"attributes.status = 'RUNNING' and tags.`{HOST_TAG}` = '{host}'", max_results=50000
    )
    closed = []
    # a sweep's parent last, so that the job states it records are the children's final ones
    for run in sorted(running, key=lambda r: r.data.tags.get("sensorbot.role") == "sweep_parent"):
        pid = run.data.tags.get(PID_TAG, "")
        if not pid.isdigit() or process_alive(int(pid), run.data.tags.get(PROCESS_START_TAG, "")):
            continue
        reason = (
            f"process {pid} on {host} ended without closing the run; closed by process {os.getpid()} "
            f"at {time.strftime('%Y-%m-%dT%H:%M:%S%z')}"
        )
        client.set_tag(run.info.run_id, KILLED_TAG, reason)
        from sensorbot.tracking.sweep import record_jobs

        if run.data.tags.get("sensorbot.role") == "sweep_parent":
            record_jobs(client, run, killed=reason)
        client.set_terminated(run.info.run_id, status="KILLED")
        closed.append(run.info.run_id)
    if closed:
        log.warning("sensorbot: closed %d run(s) left RUNNING by processes that are gone (KILLED)", len(closed))
    return closed
