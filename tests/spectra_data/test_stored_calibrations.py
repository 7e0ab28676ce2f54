"""Stored calibrations (``instrument_calibration``'s ``task.store``): validated when read back, so that a damaged
or foreign file is an error naming the file and the key; replaced whole when written; a group's files replaced
as a set, by one run at a time, and refused when the pair was not written together."""

from __future__ import annotations

import json
import os
import stat
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sensorbot import paths
from sensorbot.paths import write_atomic
from sensorbot.registry import PREPROCESS, build
from sensorbot.spectra.instrument import intensity_calibration as ic
from sensorbot.spectra.instrument import stored as stored_module
from sensorbot.spectra.instrument import wavenumber_calibration as wc
from sensorbot.spectra.instrument.instruments import GroupCalibration, apply_calibrations, read_store, store
from sensorbot.spectra.instrument.stored import StoredCalibrationError
from sensorbot.spectra.model import Spectrum
from tests.conftest import require_shared

WAVE = wc.WavenumberCalibration(
    "X",
    785.0,
    (200.0, 1800.0),
    [0.5, 0.1],
    silicon_offset=-1.0,
    lines=[{"measured": 300.0, "residual": float("nan"), "used": False}, {"measured": 900.0, "used": True}],
    silicon=[{"file": "si.txt", "position": 521.45, "height": 1000.0}],
    windows=[
        {"start": None, "stop": 1000.0, "domain": (200.0, 990.0), "coefficients": [0.4, 0.1], "lines": 5},
        {"start": 1000.0, "stop": None, "domain": (1010.0, 1800.0), "coefficients": [0.6, 0.1], "lines": 6},
    ],
    loo_rms={"global": float("nan"), "windows": 0.2},
)
INTENSITY = ic.IntensityCalibration("X", "SRM2241", 785.0, [200.0, 1000.0, 1800.0], [0.9, 1.0, 1.2])


def group(wavenumber: wc.WavenumberCalibration | None, intensity: ic.IntensityCalibration | None) -> GroupCalibration:
    return GroupCalibration("X_01", "X", 785.0, wavenumber=wavenumber, wavenumber_from="X_01", intensity=intensity)


def spectrum() -> Spectrum:
    return Spectrum(np.linspace(100.0, 2000.0, 200), np.ones(200), {"instrument": "X", "OP": "01"})


def test_a_stored_calibration_reads_back_as_written(tmp_path: Path) -> None:
    paths = store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    assert [p.name for p in paths] == ["X_01.wavenumber.json", "X_01.intensity.json"]
    wave, intensity = wc.WavenumberCalibration.load(paths[0]), ic.IntensityCalibration.load(paths[1])
    assert wave.to_json() == WAVE.to_json()  # NaN != NaN: compare the JSON
    assert intensity == replace(INTENSITY, wavenumber_digest=stored_module.digest(paths[0].read_bytes()))
    assert wave.lines[1]["used"] is True and wave.domain == (200.0, 1800.0)
    (out,) = apply_calibrations([spectrum()], read_store(tmp_path))
    axis, y = INTENSITY.apply(*WAVE.calibrate_spectrum(spectrum().wavenumbers, spectrum().intensities))
    np.testing.assert_array_equal(out.wavenumbers, axis)
    np.testing.assert_array_equal(out.intensities, y)


def edit(key: str, value: object) -> Callable[[str], str]:
    """A damage to the written JSON text: ``key`` set to ``value``."""
    return lambda text: json.dumps({**json.loads(text), key: value})


def drop(key: str) -> Callable[[str], str]:
    return lambda text: json.dumps({k: v for k, v in json.loads(text).items() if k != key})


# case -> (which file, how the written file is damaged, what the error must say besides the file's path)
DAMAGED: dict[str, tuple[str, Callable[[str], str], str]] = {
    "truncated": ("wavenumber", lambda text: text[:60], "the file: Invalid JSON"),
    "not an object": ("wavenumber", lambda text: "[1, 2]", "the file: Input should be an object"),
    "an unknown key": ("wavenumber", edit("evil", 1), "evil: Unexpected keyword argument"),
    "a missing key": (
        "wavenumber",
        drop("coefficients"),
        "coefficients",
    ),
    "a text coefficient": ("wavenumber", edit("coefficients", ["0.5", 0.1]), "coefficients.0: Input should be a valid"),
    "a reversed domain": (
        "wavenumber",
        edit("domain", [1800.0, 200.0]),
        "domain: [1800.0, 200.0] is not an increasing",
    ),
    "a NaN zero": ("wavenumber", edit("silicon_offset", float("nan")), "silicon_offset: nan is not a finite shift"),
    "a window without its curve": (
        "wavenumber",
        edit("windows", [{"start": None, "stop": 900.0, "lines": 3}]),
        "windows.0.domain: Field required",
    ),
    "an infinite window coefficient": (
        "wavenumber",
        edit(
            "windows", [{"start": None, "stop": 900.0, "domain": [200.0, 890.0], "coefficients": [1e999], "lines": 3}]
        ),
        "windows.0.coefficients: [inf] are not finite",
    ),
    "a descending shift": ("intensity", edit("shift", [1800.0, 1000.0, 200.0]), "shift: not a finite increasing axis"),
    "a negative correction": ("intensity", edit("correction", [0.9, -1.0, 1.2]), "correction: not finite and positive"),
    "unequal lengths": ("intensity", edit("correction", [0.9, 1.0]), "shift and correction: 3 and 2 values"),
    "a number as text": ("intensity", edit("laser_nm", "785"), "laser_nm: Input should be a valid number"),
    "a digest that is no SHA-256": ("intensity", edit("wavenumber_digest", "abc"), "wavenumber_digest: 'abc' is not"),
}


@pytest.mark.parametrize("case", DAMAGED)
def test_a_damaged_stored_calibration_is_refused_naming_the_file_and_the_key(tmp_path: Path, case: str) -> None:
    kind, how, expected = DAMAGED[case]
    store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    path = tmp_path / f"X_01.{kind}.json"
    path.write_text(how(path.read_text()))
    with pytest.raises(StoredCalibrationError) as refused:  # the datasets' `calibrated` option
        apply_calibrations([spectrum()], read_store(tmp_path))
    assert str(path) in str(refused.value) and expected in str(refused.value), str(refused.value)
    with pytest.raises(Exception) as step:  # the preprocess step, built from its YAML node
        build(PREPROCESS, {"name": f"{kind}_calibration", "file": str(path)})
    assert str(path) in str(step.value) and expected in str(step.value), str(step.value)


def test_a_re_run_replaces_a_groups_files_as_a_set_and_leaves_other_groups(tmp_path: Path) -> None:
    other = GroupCalibration("Y_01", "Y", 785.0, wavenumber=WAVE, wavenumber_from="Y_01", intensity=INTENSITY)
    store({"X_01": group(WAVE, INTENSITY), "Y_01": other}, tmp_path)
    before_y = {p.name: p.read_text() for p in tmp_path.glob("Y_01.*")}
    moved = wc.WavenumberCalibration("X", 785.0, (200.0, 1800.0), [0.7, 0.1])
    # this time X_01's SRM was refused: its old intensity curve, made on the old axis, must not stay beside
    assert [p.name for p in store({"X_01": group(moved, None)}, tmp_path)] == ["X_01.wavenumber.json"]
    assert sorted(p.name for p in tmp_path.glob("*.json")) == [
        "X_01.wavenumber.json",
        "Y_01.intensity.json",
        "Y_01.wavenumber.json",
    ]
    assert wc.WavenumberCalibration.load(tmp_path / "X_01.wavenumber.json") == moved
    assert {p.name: p.read_text() for p in tmp_path.glob("Y_01.*")} == before_y
    (out,) = apply_calibrations([spectrum()], read_store(tmp_path))
    assert out.metadata["wavenumber_calibrated"] and not out.metadata["intensity_calibrated"]


def test_a_write_that_fails_midway_leaves_the_previous_calibration_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def killed(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", killed)
    moved = wc.WavenumberCalibration("X", 785.0, (200.0, 1800.0), [0.7, 0.1])
    with pytest.raises(OSError, match="No space left"):
        store({"X_01": group(moved, INTENSITY)}, tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no half file, no temporary left


def test_stored_files_get_the_umasks_permissions(tmp_path: Path) -> None:
    previous = os.umask(0o022)
    try:
        paths = store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    finally:
        os.umask(previous)
    assert {oct(stat.S_IMODE(p.stat().st_mode)) for p in paths} == {oct(0o644)}  # readable to the lab, as any file


def test_writes_go_through_a_temporary_file_and_a_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    renames: list[tuple[str, str]] = []
    real = os.replace

    def recorded(src: str, dst: str) -> None:
        renames.append((Path(src).name, Path(dst).name))
        real(src, dst)

    monkeypatch.setattr(paths.os, "replace", recorded)
    store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    assert [dst for _, dst in renames] == ["X_01.wavenumber.json", "X_01.intensity.json"]
    assert all(src.startswith(f".{dst}.") and src.endswith(".tmp") for src, dst in renames)


def test_a_damaged_file_in_the_dataset_options_store_is_refused_before_the_run(sensorbot_app, tmp_path: Path) -> None:
    """The config check reads every stored file, also of groups the run would not touch: no run starts."""
    require_shared()
    folder = tmp_path / "calibrations"
    store({"X_01": group(WAVE, INTENSITY)}, folder)
    (folder / "ICV_BW785_100.wavenumber.json").write_text('{"instrument": "ICV_BW785", "laser_nm": 785.0, "dom')
    run = sensorbot_app("experiment=raman_evaluate_ramanchada2", f"dataset.calibrated={folder}")
    assert run.returncode == 1, run.output[-3000:]
    assert "sensorbot: error: dataset" in run.output, run.output[-3000:]
    assert f"{folder / 'ICV_BW785_100.wavenumber.json'}: not a WavenumberCalibration" in run.output, run.output[-3000:]
    assert "Traceback" not in run.output and run.run_id is None


def test_an_intensity_curve_beside_a_wavenumber_file_it_was_not_stored_with_is_refused(tmp_path: Path) -> None:
    """What a run killed between its two writes leaves: the new wavenumber file beside the old curve."""
    store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    moved = wc.WavenumberCalibration("X", 785.0, (200.0, 1800.0), [0.7, 0.1])
    write_atomic(tmp_path / "X_01.wavenumber.json", moved.to_json())
    with pytest.raises(StoredCalibrationError) as refused:
        read_store(tmp_path)
    message = str(refused.value)
    assert str(tmp_path / "X_01.intensity.json") in message and str(tmp_path / "X_01.wavenumber.json") in message
    assert "stored on another wavenumber calibration" in message and "task.store" in message
    assert read_store(tmp_path, intensity=False)["X_01"][0] == moved  # the wavenumber file alone is still usable


@pytest.mark.parametrize("which", ["a curve without a digest beside its axis file", "a curve whose axis file is gone"])
def test_an_intensity_curve_whose_wavenumber_pairing_does_not_hold_is_refused(tmp_path: Path, which: str) -> None:
    store({"X_01": group(WAVE, INTENSITY)}, tmp_path)
    curve = tmp_path / "X_01.intensity.json"
    if which.startswith("a curve without"):  # as a file stored before curves recorded their axis
        curve.write_text(drop("wavenumber_digest")(curve.read_text()))
    else:
        (tmp_path / "X_01.wavenumber.json").unlink()
    with pytest.raises(StoredCalibrationError, match="run instrument_calibration again") as refused:
        read_store(tmp_path)
    assert str(curve) in str(refused.value)


def test_a_curve_made_on_the_instruments_own_axis_reads_back_without_a_wavenumber_file(tmp_path: Path) -> None:
    store({"X_01": group(None, INTENSITY)}, tmp_path)
    assert json.loads((tmp_path / "X_01.intensity.json").read_text())["wavenumber_digest"] is None
    assert read_store(tmp_path) == {"X_01": (None, INTENSITY)}


def test_concurrent_stores_of_one_group_leave_one_runs_pair(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run A pauses after its first file; run B stores the same group meanwhile. Without the folder's lock B
    would finish inside the pause and A's curve would land beside B's wavenumber file."""
    first_written, b_done = threading.Event(), threading.Event()
    real = write_atomic

    def paused(path: Path, text: str) -> None:
        real(path, text)
        if threading.current_thread().name == "A" and path.name.endswith("wavenumber.json"):
            first_written.set()
            b_done.wait(timeout=2.0)  # B cannot finish while A holds the lock: the wait runs out

    monkeypatch.setattr("sensorbot.spectra.instrument.instruments.write_atomic", paused)
    wave_a, curve_a = WAVE, INTENSITY
    wave_b = wc.WavenumberCalibration("X", 785.0, (200.0, 1800.0), [0.7, 0.1])
    curve_b = replace(INTENSITY, correction=[1.1, 1.0, 0.8])

    def run_b() -> None:
        first_written.wait(timeout=30.0)
        store({"X_01": group(wave_b, curve_b)}, tmp_path)
        b_done.set()

    threads = [
        threading.Thread(target=store, args=({"X_01": group(wave_a, curve_a)}, tmp_path), name="A"),
        threading.Thread(target=run_b, name="B"),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60.0)
    assert b_done.is_set() and not any(t.is_alive() for t in threads)
    wave, curve = read_store(tmp_path)["X_01"]
    assert (wave, curve.correction) == (wave_b, curve_b.correction)  # B ran after A, whole


def test_a_store_waits_for_the_folders_lock_and_says_which_folder_when_it_gives_up(tmp_path: Path) -> None:
    with stored_module.store_lock(tmp_path):
        done = []
        writer = threading.Thread(target=lambda: done.append(store({"X_01": group(WAVE, INTENSITY)}, tmp_path)))
        writer.start()
        writer.join(timeout=0.5)
        assert not done and not list(tmp_path.glob("*.json"))  # still waiting: nothing written under the lock
        with pytest.raises(StoredCalibrationError, match=f"{tmp_path}: another run has held"):
            with stored_module.store_lock(tmp_path, timeout_s=0.1):
                pass
    writer.join(timeout=30.0)
    assert done and read_store(tmp_path)["X_01"][0].to_json() == WAVE.to_json()
