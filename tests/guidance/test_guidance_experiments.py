"""End to end: the emulated phantom scan through the app, then its replay."""

import json

import pytest


def _replay(session, tmp_path):
    """guidance_replay in this process (the app is exercised by the recording runs)."""
    from omegaconf import OmegaConf

    from sensorbot.experiments.base import RunContext
    from sensorbot.registry import EXPERIMENT, build

    node = {"name": "guidance_replay", "session": str(session)}
    ctx = RunContext(cfg=OmegaConf.create({"task": node}), output_dir=tmp_path / "replay")
    return build(EXPERIMENT, node).run(ctx)


TARGETS = (
    "task.plan={kind: targets, targets_mm: [[-25,-20,0],[-20,-25,5],[25,-20,0],[30,-15,-5],"
    "[-25,22,0],[-20,20,5],[25,22,0],[28,20,-5],[0,0,0],[0,40,0]]}"
)


@pytest.mark.slow
def test_phantom_scan_markers_accurate_and_replay_identical(sensorbot_app, tmp_path):
    scan = sensorbot_app("experiment=guidance_phantom", "task.igtl_port=0", TARGETS)
    assert scan.returncode == 0, scan.output[-3000:]
    m = scan.metrics
    # Issue 8: >= 95 % marker accuracy, markers within 1 mm of the true touched positions (true model).
    assert m["n_markers"] == 8 and m["unreachable_targets"] == 0
    assert m["marker_accuracy"] >= 0.95 and m["detection_accuracy"] == 1.0
    assert m["marker_position_error_max_mm"] < 1.0
    assert m["registration_fre_rms_mm"] < 0.5
    assert m["ar_reprojection_error_mean_px"] < 2.0
    assert (scan.output_dir / "figures" / "ar_overlay.png").stat().st_size > 1000
    logged = {a.path for a in scan.client().list_artifacts(scan.run_id, "session")}
    assert {"session/markers.jsonl", "session/tracking.jsonl", "session/spectra.jsonl"} <= logged

    r = _replay(scan.output_dir / "session", tmp_path)
    assert r["replayed_markers"] == r["recorded_markers"] == 8
    assert r["replay_label_mismatches"] == 0
    assert r["replay_marker_max_difference_mm"] == 0.0
    assert r["replayed_tracking_samples"] == m["recorded_tracking_samples"]


@pytest.mark.slow
def test_hand_held_session_survives_arm_faults_and_replays(sensorbot_app, tmp_path):
    # The disconnect falls in the first second, while the scripted operator still rests (the first
    # pedal press is at 1.5 s): a press during an outage would be lost, as with a real arm.
    faults = (
        "task.arm_faults=[{kind: corrupt_byte, every: 37}, {kind: truncate, at: [300]},"
        " {kind: disconnect, at: [20], down_s: 0.6}]"
    )
    session = sensorbot_app("experiment=guidance_session", "task.igtl_port=0", faults)
    assert session.returncode == 0, session.output[-3000:]
    m = session.metrics
    assert m["n_triggers"] == 11 and m["n_markers"] == 4  # 7 fiducials, then one scan per object
    assert m["marker_accuracy"] >= 0.95 and m["marker_position_error_max_mm"] < 1.0
    assert m["arm_dropped_packets"] > 0 and m["arm_reconnects"] == 1 and m["tracking_lost_events"] >= 1
    # Every accepted sample recorded once, in device-time order.
    lines = (session.output_dir / "session" / "tracking.jsonl").read_text().splitlines()
    times = [json.loads(line)["device_time_s"] for line in lines]
    assert len(times) == m["recorded_tracking_samples"]
    assert all(later > earlier for earlier, later in zip(times[:-1], times[1:], strict=True))

    replay = _replay(session.output_dir / "session", tmp_path)
    assert replay["replayed_markers"] == 4 and replay["replay_label_mismatches"] == 0
    assert replay["replay_marker_max_difference_mm"] == 0.0
