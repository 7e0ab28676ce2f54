"""Probe tracking (Eq. 4.1-4.4) against an independent modified-DH product, and session recording."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sensorbot.guidance.scan_session import SessionRecorder, read_stream
from sensorbot.guidance.tracking import EE_T_RP_SEED, ProbeTracker
from sensorbot.registry import ROBOT_MODEL, build

ROOT = Path(__file__).resolve().parents[2]

# Seed Table 4.1 (MicroScribe G2X): a_{i-1} (mm), d_i (mm), alpha_{i-1} (multiples of pi); row 6 fixed.
TABLE_4_1 = [
    (0.0, 210.82, 0.0),
    (24.18, -22.53, 0.4999),
    (260.68, -0.30, -0.0002),
    (13.89, 234.70, 0.4972),
    (-10.26, 8.10, -0.5007),
    (10.16, -134.16, -0.4994),
]


def craig(alpha, a, theta, d):
    """Craig's modified DH link transform (seed Eq. 2.10), written out element by element."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])


def test_probe_tip_matches_table_4_1_chain_times_eq_4_3_and_registration():
    node = yaml.safe_load((ROOT / "conf/robot/microscribe_g2x.yaml").read_text())
    robot = build(ROBOT_MODEL, node).robot
    s_t_b = np.eye(4)
    s_t_b[:3, :3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    s_t_b[:3, 3] = [100.0, -50.0, 20.0]
    tracker = ProbeTracker(robot, s_t_b=s_t_b)
    q = np.random.default_rng(0).uniform(-1.5, 1.5, (20, 5))
    poses = tracker.poses(q)
    for k in range(len(q)):
        chain = np.eye(4)
        for i, (a, d, alpha) in enumerate(TABLE_4_1):
            chain = chain @ craig(alpha * np.pi, a, q[k, i] if i < 5 else 0.0, d)
        expected = s_t_b @ chain @ EE_T_RP_SEED
        # Table 4.1 rounds alpha to 4 digits of pi and lengths to 0.01 mm; the YAML holds Table 5.9's
        # more precise values, so the two chains agree to the rounding (about 1 mm at the probe tip).
        np.testing.assert_allclose(poses[k][:3, 3], expected[:3, 3], atol=1.5)
    np.testing.assert_allclose(tracker.tips(q), poses[:, :3, 3])
    # With the YAML's own parameters the independent chain agrees exactly.
    rows = [(j["alpha"], j["a"], j["theta"], j["d"]) for j in node["joints"]]
    for k in range(len(q)):
        chain = np.eye(4)
        for i, (alpha, a, theta, d) in enumerate(rows):
            chain = chain @ craig(alpha, a, theta + (q[k, i] if i < 5 else 0.0), d)
        np.testing.assert_allclose(poses[k], s_t_b @ chain @ EE_T_RP_SEED, atol=1e-9)


def test_stale_flag_after_the_configured_time():
    robot = build(ROBOT_MODEL, yaml.safe_load((ROOT / "conf/robot/microscribe_g2x.yaml").read_text())).robot
    tracker = ProbeTracker(robot, stale_after_s=0.5)
    assert tracker.current(0.0) is None
    tracker.update(np.zeros(5), timestamp_s=10.0)
    assert not tracker.current(10.4).stale
    assert tracker.current(10.6).stale
    with pytest.raises(ValueError):
        ProbeTracker(robot, ee_t_rp=np.ones((4, 4)))


def test_recorder_flushes_each_record_and_reader_survives_a_torn_line(tmp_path):
    recorder = SessionRecorder(tmp_path)
    recorder.write("tracking", {"joints": np.arange(5.0), "device_time_s": 1.0})
    # Flushed: another reader sees the record while the recorder is still open.
    assert json.loads((tmp_path / "tracking.jsonl").read_text())["joints"] == [0, 1, 2, 3, 4]
    recorder.write("tracking", {"joints": np.arange(5.0), "device_time_s": 2.0})
    recorder.close()
    with (tmp_path / "tracking.jsonl").open("a") as file:
        file.write('{"joints": [0, 1')  # a crash in the middle of a write
    records = list(read_stream(tmp_path, "tracking"))
    assert [r["device_time_s"] for r in records] == [1.0, 2.0]
    again = SessionRecorder(tmp_path)
    again.write("markers", {"seq": 0})
    again.close()
    assert (tmp_path / "tracking.jsonl").read_text().count("\n") == 2
