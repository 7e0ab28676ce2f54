"""VERAX and AESOP drivers against their emulator processes on a real pty."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from sensorbot.devices.aesop import AesopRobot
from sensorbot.devices.emulator import EmulatorProcess
from sensorbot.devices.line_protocol import DeviceRefused, decode_line, encode_array, encode_line
from sensorbot.devices.link import ProtocolError
from sensorbot.devices.verax import VeraxSpectrometer, raman_shift_to_wavelength_nm, write_library
from sensorbot.registry import DATASET, build

ROOT = Path(__file__).resolve().parents[2]
AESOP = yaml.safe_load((ROOT / "conf/robot/aesop1000.yaml").read_text())


def test_line_codec_rejects_damage():
    line = encode_line("OK 1 2 3")
    assert decode_line(line) == "OK 1 2 3"
    damaged = bytearray(line)
    damaged[3] ^= 0x04
    with pytest.raises(ProtocolError):
        decode_line(bytes(damaged))
    with pytest.raises(ProtocolError):
        decode_line(line[:-1])
    assert encode_array(np.array([1.0]))[:1] == b"#"


def test_raman_shift_axis_of_a_785_nm_laser():
    # 1000 cm^-1 from 785 nm: 1e7 / (12738.854 - 1000) cm^-1 = 851.872 nm.
    assert raman_shift_to_wavelength_nm(np.array([1000.0]), 785.0)[0] == pytest.approx(851.872, abs=0.001)


@pytest.fixture(scope="module")
def rampp():
    return build(DATASET, {"name": "rampp"}).load()


@pytest.fixture(scope="module")
def library(rampp, tmp_path_factory):
    path = tmp_path_factory.mktemp("verax") / "library.npz"
    return str(write_library(path, rampp.wavenumbers, rampp.intensities, rampp.labels))


def test_verax_serves_real_spectra_with_shot_noise_and_limits(rampp, library):
    faults = [{"kind": "corrupt_byte", "at": [6]}, {"kind": "truncate", "at": [9]}]
    params = {"sample": "PE", "seed": 1, "library_npz": library}
    with EmulatorProcess("verax", params=params, faults=faults) as emu:
        spectrometer = VeraxSpectrometer(url=emu.url, integration_time_us=20_000)
        spectrometer.connect()
        try:
            lo, hi = spectrometer.integration_time_micros_limits
            with pytest.raises(DeviceRefused):
                spectrometer.integration_time_micros(lo - 1)
            spectrometer.laser(True)
            spectrometer.dark()
            short = np.array([spectrometer.intensities(correct_dark_counts=True) for _ in range(3)])
            spectrometer.integration_time_micros(80_000)
            spectrometer.dark()
            long = spectrometer.intensities(correct_dark_counts=True)
            shift = spectrometer.wavenumbers()
            spectrometer.command("SIM INTERLOCK OPEN")
            assert not spectrometer.interlock_closed
            with pytest.raises(DeviceRefused) as interlock:
                spectrometer.laser(True)
            assert interlock.value.code == 4
        finally:
            spectrometer.close()
    # Signal scales with integration time; the shape is a real PE spectrum of the dataset.
    assert long.mean() / short.mean() == pytest.approx(4.0, rel=0.1)
    references = np.array([np.interp(shift, rampp.wavenumbers, row) for row in rampp.intensities])
    corr = [np.corrcoef(long, ref)[0, 1] for ref in references]
    assert rampp.labels[int(np.argmax(corr))] == "PE"
    assert max(corr) > 0.95
    # Shot noise: repeated acquisitions differ, roughly by sqrt(counts).
    spread = short.std(axis=0).mean()
    assert 0.3 * np.sqrt(short.mean()) < spread < 3 * np.sqrt(short.mean())


def test_verax_saturation_flagged(library):
    params = {"sample": "PS", "peak_counts_per_s": 5e7, "library_npz": library}
    with EmulatorProcess("verax", params=params) as emu:
        spectrometer = VeraxSpectrometer(url=emu.url, integration_time_us=20_000)
        spectrometer.connect()
        try:
            spectrometer.laser(True)
            counts = spectrometer.intensities()
        finally:
            spectrometer.close()
    assert spectrometer.last_saturated and counts.max() == spectrometer.max_intensity


def test_aesop_moves_within_limits_refuses_beyond_and_estops():
    with EmulatorProcess("aesop", params={"robot": AESOP, "velocity_limits": [200, 4, 4, 4, 4, 4]}) as emu:
        robot = AesopRobot(url=emu.url)
        robot.connect()
        try:
            assert robot.n_joints == 6
            np.testing.assert_allclose(robot.limits[0], [0.0, 320.0])
            target = np.array([100.0, 0.3, -0.4, 0.5, 0.2, -1.0])
            robot.move_to(target)
            _, q = robot.joints()
            np.testing.assert_allclose(q, target, atol=1e-8)
            with pytest.raises(DeviceRefused) as refused:
                robot.move_to([400.0, 0, 0, 0, 0, 0], wait=False)
            assert refused.value.code == 2
            robot.move_to(np.zeros(6) + [50, 0, 0, 0, 0, 0], wait=False)
            robot.emergency_stop()
            assert robot.status() == "ESTOP"
            _, frozen = robot.joints()
            assert not np.allclose(frozen, [50, 0, 0, 0, 0, 0])
            with pytest.raises(DeviceRefused) as estop:
                robot.move_to(target)
            assert estop.value.code == 5
            robot.reset()
            robot.move_to(target)
            assert robot.status() == "IDLE"
        finally:
            robot.close()
