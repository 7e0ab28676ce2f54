"""Drivers against their emulators running as separate processes on a real pty (and TCP), with faults."""

import time

import numpy as np
import pytest

from sensorbot.devices.emulator import EmulatorProcess
from sensorbot.devices.microscribe import MicroScribeArm
from sensorbot.devices.polaris import NdiError, PolarisTracker
from sensorbot.registry import DEVICE, ConfigError, build

POSE = {"handle": 1, "position_mm": [10.0, -20.0, -1400.0], "quaternion": [0.0, 1.0, 0.0, 0.0]}
HIDDEN = {"handle": 2, "missing_s": [[0.0, 1e9]]}


def _assert_true_pose(tool):
    assert tool.status == "valid"
    np.testing.assert_allclose(tool.position_mm, POSE["position_mm"], atol=1e-3)
    np.testing.assert_allclose(tool.quaternion, POSE["quaternion"], atol=1e-6)


@pytest.mark.parametrize("reply_format", ["bx", "tx"])
def test_polaris_tracks_and_reports_missing_tools(reply_format):
    with EmulatorProcess("polaris", params={"tools": [POSE, HIDDEN]}) as emu:
        tracker = build(DEVICE, {"name": "polaris", "url": emu.url, "reply_format": reply_format})
        tracker.connect()
        try:
            assert tracker.handles == [1, 2]
            frames = [tracker.read_frame() for _ in range(5)]
            time.sleep(0.1)
            frames.append(tracker.read_frame())
        finally:
            tracker.close()
    numbers = [f.frame for f in frames]
    assert numbers == sorted(numbers) and numbers[-1] > numbers[0]
    assert frames[-1].device_time_s == pytest.approx(numbers[-1] / 60.0)
    for frame in frames:
        _assert_true_pose(frame.tools[1])
        assert frame.tools[2].status == "missing"
    assert not tracker.is_stale(1, now=frames[-1].host_time_s)
    assert tracker.is_stale(2)


def test_polaris_mode_and_command_errors_surface_as_ndi_errors():
    with EmulatorProcess("polaris", params={"tools": [POSE]}) as emu:
        tracker = PolarisTracker(url=emu.url)
        tracker.connect()
        try:
            with pytest.raises(NdiError) as unknown:
                tracker.command("FROB")
            assert unknown.value.code == 0x01
            tracker.command("TSTOP")
            with pytest.raises(NdiError) as mode:
                tracker.command("TX", "0001")
            assert mode.value.code == 0x0C
        finally:
            tracker.close()


@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_polaris_survives_every_fault_kind_without_accepting_a_damaged_frame(transport):
    faults = [
        {"kind": "corrupt_byte", "at": [12, 15, 19]},
        {"kind": "bad_checksum", "at": [13]},
        {"kind": "truncate", "at": [17]},
        {"kind": "timeout", "at": [21]},
        {"kind": "disconnect", "at": [24], "down_s": 0.2},
    ]
    with EmulatorProcess("polaris", params={"tools": [POSE]}, faults=faults, transport=transport) as emu:
        tracker = PolarisTracker(url=emu.url, timeout_s=0.2)
        tracker.connect()
        try:
            frames = [tracker.read_frame() for _ in range(30)]
        finally:
            tracker.close()
    for frame in frames:
        _assert_true_pose(frame.tools[1])
    assert tracker.retried >= 6
    assert tracker.link is None


def test_driver_config_is_validated():
    with pytest.raises(ConfigError, match="tracking_baudrate"):
        build(DEVICE, {"name": "polaris", "tracking_baudrate": 12345})
    with pytest.raises(ConfigError, match="Did you mean .timeout_s."):
        build(DEVICE, {"name": "polaris", "timeout": 1.0})


WAYPOINTS = [
    {"t_s": 0.0, "joints_rad": [0.1, 0.5, -0.5, 0.2, 0.3]},
    {"t_s": 1e6, "joints_rad": [0.1, 0.5, -0.5, 0.2, 0.3]},
]


def test_microscribe_sign_on_queries_and_poll():
    with EmulatorProcess("microscribe", params={"waypoints": WAYPOINTS, "serial": "ABC123"}) as emu:
        arm = build(DEVICE, {"name": "microscribe", "url": emu.url})
        arm.connect()
        try:
            sample = arm.read_sample()
        finally:
            arm.close()
    assert arm.info["serial"] == "ABC123" and arm.info["model"] == "G2X"
    assert arm.encoder_bits == [14] * 5
    np.testing.assert_allclose(sample.joints_rad, WAYPOINTS[0]["joints_rad"], atol=np.pi / 2**14)


def test_microscribe_stream_drops_damaged_packets_and_resumes_after_disconnect():
    faults = [
        {"kind": "corrupt_byte", "every": 9},
        {"kind": "truncate", "at": [30, 31]},
        {"kind": "bad_checksum", "at": [40]},
        {"kind": "disconnect", "at": [60], "down_s": 0.2},
    ]
    with EmulatorProcess("microscribe", params={"waypoints": WAYPOINTS}, faults=faults) as emu:
        arm = MicroScribeArm(url=emu.url, timeout_s=0.2)
        arm.connect()
        arm.start_stream()
        try:
            samples = [arm.read_stream_sample() for _ in range(120)]
        finally:
            arm.close()
    for sample in samples:
        np.testing.assert_allclose(sample.joints_rad, WAYPOINTS[0]["joints_rad"], atol=np.pi / 2**14)
    # Every accepted packet is a new one: device times strictly increase within a connection.
    times = np.array([s.device_time_s for s in samples])
    assert np.all(np.diff(times) != 0)
    assert arm.dropped_packets >= 8
