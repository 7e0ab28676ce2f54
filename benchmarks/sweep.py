"""Sweep launchers side by side: a 12-job sweep with Hydra's basic launcher and with the joblib launcher
(2 workers), in one run of this script; prints both wall times and the speed-up (goal: joblib >= 1.6x).

    .venv/bin/python benchmarks/sweep.py [--jobs 12] [extra overrides ...]

Each job is a short real experiment (default: the noisy MicroScribe calibration with the seed's
Nelder-Mead technique, about 12 s of computation), seeded 1..N. A job much shorter than a worker's
start-up (importing sensorbot, mlflow, torch: several seconds) cannot gain from parallel workers. BLAS
is pinned to one thread per process for both launchers, so the comparison is between running jobs one
after another and two at a time, not between thread pools.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_JOB = ["experiment=calibration_noisy", "robot=microscribe_g2x", "calibration=fixed_point_nm"]


def sweep(launcher: list[str], jobs: int, extra: list[str], root: Path) -> float:
    seeds = ",".join(str(i) for i in range(1, jobs + 1))
    command = [
        sys.executable, "-m", "sensorbot.app", "-m", *launcher, *extra, f"seed={seeds}",
        f"tracking.root={root / 'runs'}", f"hydra.sweep.dir={root / 'multirun'}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    start = time.perf_counter()
    proc = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"sweep failed ({' '.join(launcher) or 'basic'}):\n{proc.stdout[-3000:]}{proc.stderr[-3000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--jobs", type=int, default=12)
    parser.add_argument("overrides", nargs="*", default=DEFAULT_JOB)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        basic = sweep([], args.jobs, args.overrides, Path(tmp) / "basic")
        joblib = sweep(["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], args.jobs, args.overrides,
                       Path(tmp) / "joblib")  # fmt: skip
    print(f"sweep of {args.jobs} jobs ({' '.join(args.overrides)}) on {os.cpu_count()} cores")
    print(f"basic launcher:            {basic:7.1f} s")
    print(f"joblib launcher, 2 workers: {joblib:6.1f} s")
    print(f"speed-up joblib/basic:     {basic / joblib:7.2f}x  (goal >= 1.6x)")


if __name__ == "__main__":
    main()
