"""``hydra/launcher=joblib`` where a dead worker fails only its own job.

Hydra's joblib launcher runs all jobs through one loky pool; when one worker dies (``kill -9``, out of
memory, a crash in native code) loky declares the whole pool broken and kills the other workers, so
healthy jobs fail with it and jobs not yet started never run. This launcher keeps joblib's job
function and settings (``n_jobs``: how many jobs run at once) but runs the jobs in ``n_jobs`` lanes,
each a single-worker loky executor reused for the lane's next job: a dead worker fails only its job,
which is recorded FAILED with the reason, its lane starts a new worker, and every other job runs to
its end. A SIGTERM/SIGINT of the launching process kills the workers
(their runs end KILLED through :func:`sensorbot.tracking.sweep.finish_sweep`); a worker whose
launching process died (``kill -9``) stops itself (:func:`sensorbot.tracking.lifecycle.watch_parent`).
"""

from __future__ import annotations

import logging
import os
import re
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, setup_globals
from hydra.errors import CompactHydraException
from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher

log = logging.getLogger(__name__)


class WorkerDied(CompactHydraException):
    """The process running a sweep job ended before the job returned (Hydra prints it as one line)."""


STOP_TIMEOUT_S = 10.0
"""Longest wait for one killed worker process to exit, s."""


class IsolatedJoblibLauncher(JoblibLauncher):
    """Joblib's launcher with one worker process per lane of concurrent jobs (see the module docstring)."""

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import joblib

        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        n_jobs = max(1, min(joblib.effective_n_jobs(int(self.joblib.get("n_jobs") or -1)), len(job_overrides)))
        log.info("Joblib (%d lanes, one worker process each) is launching %d jobs", n_jobs, len(job_overrides))
        log.info("Launching jobs, sweep output dir : %s", sweep_dir)
        for idx, overrides in enumerate(job_overrides):
            log.info("\t#%d : %s", initial_job_idx + idx, " ".join(filter_overrides(overrides)))
        state = Singleton.get_state()
        self._executors: set[Any] = set()
        # One lane per concurrent job: a single-worker process kept for the lane's next jobs (the imports
        # are paid once per lane, as with joblib's own pool) and replaced only after its worker died.
        self._lanes = threading.local()
        self._lock = threading.Lock()
        self._stopping = False
        pool = ThreadPoolExecutor(max_workers=n_jobs, thread_name_prefix="sensorbot-job")
        futures = [
            pool.submit(self._run_isolated, initial_job_idx + i, list(overrides), state)
            for i, overrides in enumerate(job_overrides)
        ]
        try:
            return [future.result() for future in futures]
        finally:
            self._stop_all()
            pool.shutdown(wait=False, cancel_futures=True)

    def _stop_all(self) -> None:
        with self._lock:
            self._stopping = True
            executors = list(self._executors)
        workers = [w for executor in executors for w in list(getattr(executor, "_processes", {}).values())]
        for executor in executors:
            executor.shutdown(wait=False, kill_workers=True)
        # A worker that outlived the kill could still open or close a child run after the sweep's parent
        # has listed its jobs (the parent would then call a finished job NOT_RUN): wait until each is gone.
        for worker in workers:
            worker.join(timeout=STOP_TIMEOUT_S)

    def _run_isolated(self, idx: int, overrides: list[str], state: dict[Any, Any]) -> JobReturn:
        from hydra_plugins.hydra_joblib_launcher._core import execute_job
        from joblib.externals.loky.process_executor import BrokenProcessPool, ProcessPoolExecutor

        from sensorbot.tracking.lifecycle import watch_parent

        with self._lock:
            if self._stopping:
                return JobReturn(overrides=overrides, status=JobStatus.UNKNOWN, _return_value=None)
            executor = getattr(self._lanes, "executor", None)
            if executor is None:
                executor = ProcessPoolExecutor(max_workers=1, initializer=watch_parent, initargs=(os.getpid(),))
                self._lanes.executor = executor
                self._executors.add(executor)
        try:
            future = executor.submit(
                execute_job, idx, overrides, self.hydra_context, self.config, self.task_function, state
            )
            return future.result()
        except BrokenProcessPool as exc:
            codes = re.search(r"exit codes of the workers are (\{[^}]*\})", str(exc))
            how = f"exit code {codes.group(1)}" if codes else type(exc).__name__
            reason = f"job {idx} ({' '.join(overrides)}): its worker process died ({how})"
            log.error("sensorbot: %s", reason)
            from sensorbot.tracking.sweep import fail_orphaned_child

            fail_orphaned_child(idx, reason)
            with self._lock:
                self._executors.discard(executor)
                self._lanes.executor = None
            executor.shutdown(wait=False, kill_workers=True)
            return JobReturn(overrides=overrides, status=JobStatus.FAILED, _return_value=WorkerDied(reason))
