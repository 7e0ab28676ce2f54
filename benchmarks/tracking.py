"""Tracking throughput and latency: joints → probe pose → OpenIGTLink → a pyigtl client on loopback.

Joints stream from the MicroScribe emulator (a separate process on a pty) through our driver; each
sample goes through forward kinematics of the MicroScribe model (seed Table 4.1/5.9) and the probe
offset (Eq. 4.3) and is sent as a TRANSFORM. A pyigtl client in this process records every message
it receives; it runs in its own process, as 3D Slicer would (in this process it would compete for the
GIL and measure that instead). The same pipeline is then run with pyigtl's own server as the sender
(the peer).

Latency is from the moment the driver returned the joint sample to the client's receipt of the
message (both ``time.time()`` on one machine). Goal (issue 8): ≥ 500 poses/s, p99 ≤ 5 ms.

    .venv/bin/python benchmarks/tracking.py [--seconds 10] [--rate-hz 1000]
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pyigtl
import yaml

from sensorbot.devices.emulator import EmulatorProcess
from sensorbot.devices.microscribe import MicroScribeArm
from sensorbot.guidance.openigtlink import IgtlServer
from sensorbot.guidance.tracking import ProbeTracker
from sensorbot.registry import ROBOT_MODEL, build

ROOT = Path(__file__).resolve().parents[1]
DEVICE_NAME = "ProbeTipToImage"


class RecordingClient(pyigtl.OpenIGTLinkClient):
    """pyigtl's client, noting (arrival time, message timestamp) for every message, not just the newest."""

    def __init__(self, *args, **kwargs):
        self.arrivals: list[tuple[float, float]] = []
        self.lock = threading.Lock()
        super().__init__(*args, **kwargs)

    def _receive_message_from_socket(self, ssocket):
        got = super()._receive_message_from_socket(ssocket)
        if got:
            now = time.time()
            with self.lock_incoming_messages:
                messages = list(self.incoming_messages.values())
                self.incoming_messages.clear()
            with self.lock:
                self.arrivals.extend((now, m.timestamp) for m in messages)
        return got


def client_main(port: int, out: str) -> None:
    """The receiving process: record every message until standard input closes, then save arrivals."""
    import sys

    client = RecordingClient("127.0.0.1", port)
    sys.stdin.read()
    client.stop()
    with client.lock:
        np.save(out, np.array(client.arrivals).reshape(-1, 2))


def run(sender: str, seconds: float, rate_hz: float, emulator_url: str, tracker: ProbeTracker) -> dict[str, float]:
    port = 18950 if sender == "pyigtl" else 0
    if sender == "sensorbot":
        server = IgtlServer(port=0).start()
        port = server.port
    else:
        server = pyigtl.OpenIGTLinkServer(port=port, local_server=True)
    out = Path(tempfile.mkdtemp()) / "arrivals.npy"
    client = subprocess.Popen(
        [sys.executable, __file__, "--client", str(port), str(out)], stdin=subprocess.PIPE, cwd=ROOT
    )
    deadline = time.monotonic() + 5
    while not (server.n_clients if sender == "sensorbot" else server.is_connected()):
        if time.monotonic() > deadline:
            raise RuntimeError(f"{sender}: client did not connect")
        time.sleep(0.01)
    arm = MicroScribeArm(url=emulator_url)
    arm.connect()
    arm.start_stream()
    sent = 0
    start = time.monotonic()
    try:
        while time.monotonic() - start < seconds:
            sample = arm.read_stream_sample()
            stamp = time.time()
            pose = tracker.update(sample.joints_rad, sample.device_time_s).matrix
            if sender == "sensorbot":
                server.send_transform(DEVICE_NAME, pose, timestamp_s=stamp)
            else:
                server.send_message(pyigtl.TransformMessage(pose, timestamp=stamp, device_name=DEVICE_NAME), wait=False)
            sent += 1
        elapsed = time.monotonic() - start
        time.sleep(0.3)
    finally:
        arm.close()
        client.communicate(timeout=30)
        server.stop()
    arrivals = np.load(out)
    latency_ms = (arrivals[:, 0] - arrivals[:, 1]) * 1e3 if len(arrivals) else np.array([np.nan])
    return {
        "sent_per_s": sent / elapsed,
        "received_per_s": len(arrivals) / elapsed,
        "lost": sent - len(arrivals),
        "p50_ms": float(np.percentile(latency_ms, 50)),
        "p99_ms": float(np.percentile(latency_ms, 99)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="emulated arm stream rate")
    parser.add_argument("--client", nargs=2, metavar=("PORT", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.client:
        client_main(int(args.client[0]), args.client[1])
        return
    logging.basicConfig(level=logging.WARNING)
    robot_node = yaml.safe_load((ROOT / "conf/robot/microscribe_g2x.yaml").read_text())
    tracker = ProbeTracker(build(ROBOT_MODEL, robot_node).robot)
    waypoints = [
        {"t_s": 0.0, "joints_rad": [0.0, 0.6, -0.9, 0.1, 0.4]},
        {"t_s": 5.0, "joints_rad": [0.8, 1.0, -0.4, -0.6, 0.9]},
        {"t_s": 10.0, "joints_rad": [0.0, 0.6, -0.9, 0.1, 0.4]},
    ]
    params = {"waypoints": waypoints, "loop": True, "stream_rate_hz": args.rate_hz}
    results = {}
    with EmulatorProcess("microscribe", params=params) as emulator:
        for sender in ("sensorbot", "pyigtl"):
            results[sender] = run(sender, args.seconds, args.rate_hz, emulator.url, tracker)
    for sender, r in results.items():
        print(
            f"{sender:9s} sent {r['sent_per_s']:7.1f} poses/s, received {r['received_per_s']:7.1f} poses/s "
            f"(lost {r['lost']}), latency p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms"
        )
    ours, peer = results["sensorbot"], results["pyigtl"]
    print(
        f"ratio sensorbot/pyigtl: received poses/s {ours['received_per_s'] / peer['received_per_s']:.2f}, "
        f"p99 latency {ours['p99_ms'] / peer['p99_ms']:.2f}"
    )
    met = ours["received_per_s"] >= 500 and ours["p99_ms"] <= 5
    print(f"goal >= 500 poses/s and p99 <= 5 ms: {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
