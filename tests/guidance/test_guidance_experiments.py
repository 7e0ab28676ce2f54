"""End to end: the emulated phantom scan through the app, then its replay."""

import pytest

TARGETS = (
    "task.plan={kind: targets, targets_mm: [[-25,-20,0],[-20,-25,5],[25,-20,0],[30,-15,-5],"
    "[-25,22,0],[-20,20,5],[25,22,0],[28,20,-5],[0,0,0],[0,40,0]]}"
)


@pytest.mark.slow
def test_phantom_scan_markers_accurate_and_replay_identical(sensorbot_app):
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

    replay = sensorbot_app("experiment=guidance_replay", f"task.session={scan.output_dir / 'session'}")
    assert replay.returncode == 0, replay.output[-3000:]
    r = replay.metrics
    assert r["replayed_markers"] == r["recorded_markers"] == 8
    assert r["replay_label_mismatches"] == 0
    assert r["replay_marker_max_difference_mm"] == 0.0
    assert r["replayed_tracking_samples"] == m["recorded_tracking_samples"]
