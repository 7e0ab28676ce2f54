"""The Polaris emulator against the field's own NDI clients: scikit-surgerynditracker and ndicapi (ndicapy).

Both talk to the emulator through a real pseudo-terminal, as they would to /dev/ttyUSB0. Poses are moved
and tools hidden out of band (``EmulatorProcess.control``), which answers with the emulator's clock, so
frame numbers are checked against the emulator's own time and configured rate, never against the
speed of this machine.
"""

import os
import struct
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sensorbot.devices.emulator import EmulatorProcess
from sensorbot.devices.ndi_rom import ToolDefinition, build_rom
from sensorbot.devices.polaris import NdiError, PolarisTracker
from sensorbot.registry import DEVICE, ConfigError, build


def _peer(module):
    try:
        return pytest.importorskip(module)
    except pytest.skip.Exception:
        if os.environ.get("CI"):
            pytest.fail(f"{module} (a test dependency: pip install -e '.[test]') is not installed")
        raise


ndicapy = _peer("ndicapy")
nditracker = _peer("sksurgerynditracker.nditracker")

MARKERS = np.array([[0.0, 0.0, 0.0], [0.0, 28.59, 41.02], [0.0, 0.0, 88.0], [0.0, -44.32, 40.45]])
VICRA_BX = "Polaris Vicra Rev 007"  # scikit-surgerynditracker reads BX from it ...
SPECTRA_TX = "Polaris Spectra Rev 007"  # ... and TX from this one (its firmware list)


@pytest.fixture
def rom(tmp_path):
    path = tmp_path / "probe.rom"
    path.write_bytes(build_rom(ToolDefinition(MARKERS, part_number="8700339", manufacturer="NDI")))
    return str(path)


def _random_poses(n, seed=3):
    """Poses well inside the volume: positions in mm with 3 decimals, unit quaternions (q0 >= 0)."""
    rng = np.random.default_rng(seed)
    quats = Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
    quats *= np.sign(quats[:, :1])
    positions = np.round(rng.uniform([-200, -200, -1700], [200, 200, -1200], (n, 3)), 3)
    return quats, positions


def _emulator(rom, faults=(), **params):
    tool = {"name": "probe", "rom": rom, "position_mm": [0.0, 0.0, -1500.0]}
    return EmulatorProcess("polaris", params={"tools": [tool], **params}, faults=faults)


@pytest.mark.parametrize(("firmware", "rate_hz"), [(VICRA_BX, 60.0), (SPECTRA_TX, 40.0)])
def test_scikit_surgery_tracks_a_passive_tool_from_its_rom(rom, firmware, rate_hz):
    quats, positions = _random_poses(10)
    with _emulator(rom, firmware=firmware, frame_rate_hz=rate_hz) as emu:
        tracker = nditracker.NDITracker(
            {"tracker type": "polaris", "serial port": emu.url, "romfiles": [rom], "use quaternions": True}
        )
        assert tracker._capture_string == ("BX:0801" if firmware == VICRA_BX else "TX:0801")
        tracker.start_tracking()
        clocks, rows, numbers = [], [], []
        try:
            for i in range(100):
                if i % 10 == 0:
                    clocks.append(emu.control(tool="probe", position_mm=list(positions[i // 10]),
                                              quaternion=list(quats[i // 10])))  # fmt: skip
                    if i == 50:
                        time.sleep(0.1)  # let frames advance; the check below uses the emulator's clock
                handles, _, frames, tracking, quality = tracker.get_frame()
                assert handles == [1]
                rows.append(tracking[0][0])
                numbers.append(frames[0])
            clocks.append(emu.control(tool="probe", visible=False))
            hidden = tracker.get_frame()
            emu.control(tool="probe", visible=True)
            back = tracker.get_frame()
        finally:
            tracker.stop_tracking()
            tracker.close()
    rows = np.array(rows)
    expected_q, expected_t = np.repeat(quats, 10, axis=0), np.repeat(positions, 10, axis=0)
    # Reply precision: BX float32 (mm positions ~1e-4), TX 1e-4 for quaternions and 0.01 mm.
    atol_q, atol_t = (1e-6, 2e-4) if firmware == VICRA_BX else (5e-5, 5e-3)
    np.testing.assert_allclose(rows[:, :4], expected_q, atol=atol_q)
    np.testing.assert_allclose(rows[:, 4:], expected_t, atol=atol_t)
    # Out of view: scikit-surgery's NaN row and NaN quality, then the pose again.
    assert np.isnan(hidden[3][0]).all() and np.isnan(hidden[4][0])
    np.testing.assert_allclose(back[3][0][0][4:], positions[-1], atol=atol_t)
    # Frame numbers: between the emulator's frame counts taken before and after each block of 10
    # replies, and those counts advance as the configured rate times the emulator's elapsed time.
    numbers = np.array(numbers)
    assert np.all(np.diff(numbers) >= 0)
    for block in range(10):
        lo, hi = clocks[block]["frame"], clocks[block + 1]["frame"]
        assert np.all((lo <= numbers[10 * block : 10 * block + 10]) & (numbers[10 * block : 10 * block + 10] <= hi))
    elapsed = clocks[-1]["t"] - clocks[0]["t"]
    assert abs((clocks[-1]["frame"] - clocks[0]["frame"]) - elapsed * rate_hz) <= 1.0
    assert numbers[-1] - numbers[0] >= 0.1 * rate_hz - 1  # the 0.1 s pause shows in the frame numbers


def test_scikit_surgery_gets_ndi_error_40_for_a_malformed_rom_and_the_emulator_keeps_serving(rom, tmp_path):
    bad = tmp_path / "bad.rom"
    data = bytearray(open(rom, "rb").read())
    data[100] ^= 0xFF  # a marker coordinate changes; the checksum no longer matches
    bad.write_bytes(bytes(data))
    with _emulator(rom) as emu:
        with pytest.raises(OSError, match="0x40: Tool Definition File Error"):
            nditracker.NDITracker({"tracker type": "polaris", "serial port": emu.url, "romfiles": [str(bad)]})
        tracker = nditracker.NDITracker({"tracker type": "polaris", "serial port": emu.url, "romfiles": [rom]})
        tracker.start_tracking()
        try:
            assert np.isfinite(tracker.get_frame()[3][0]).all()
        finally:
            tracker.close()


def test_scikit_surgery_sees_a_damaged_reply_as_its_error_and_tracks_on(rom):
    # Replies: ndiProbe's INIT 0, GETINFO 1 (ERROR01, so it falls back to) VER 2; INIT 3, COMM 4, PHSR 5,
    # PHRQ 6, PVWR 7-22, PHSR 23, 24, PINIT 25, PHSR 26, PENA 27, VER 28, 29, TSTART 30, then BX from 31.
    with _emulator(rom, faults=[{"kind": "bad_checksum", "at": [32]}]) as emu:
        tracker = nditracker.NDITracker({"tracker type": "polaris", "serial port": emu.url, "romfiles": [rom]})
        tracker.start_tracking()
        try:
            assert np.isfinite(tracker.get_frame()[3][0]).all()
            with pytest.raises(OSError, match="Bad CRC on reply from Measurement System"):
                tracker.get_frame()
            assert np.isfinite(tracker.get_frame()[3][0]).all()
        finally:
            tracker.close()


def _ndicapi_session(url, rom):
    """ndicapi's raw interface, the way its own examples set up a passive tool; returns the device."""
    device = ndicapy.ndiOpen(url)
    assert device, f"ndiOpen({url}) failed"
    ndicapy.ndiCommand(device, "INIT:")
    ndicapy.ndiCommand(device, f"COMM:{ndicapy.NDI_115200:d}{ndicapy.NDI_8N1:03d}{ndicapy.NDI_NOHANDSHAKE:d}")
    ndicapy.ndiCommand(device, "PHRQ:*********1****")
    handle = ndicapy.ndiGetPHRQHandle(device)
    assert ndicapy.ndiPVWRFromFile(device, handle, rom) == 0
    ndicapy.ndiCommand(device, f"PINIT:{handle:02X}")
    ndicapy.ndiCommand(device, f"PENA:{handle:02X}D")
    ndicapy.ndiCommand(device, "TSTART:")
    return device, handle


def test_ndicapi_raw_interface_reads_the_poses_sensorbot_reads_on_the_same_run(rom):
    quats, positions = _random_poses(5, seed=11)
    with _emulator(rom) as emu:
        device, handle = _ndicapi_session(emu.url, rom)
        peer_bx, peer_tx = [], []
        try:
            for q, t in zip(quats, positions, strict=True):
                emu.control(tool="probe", position_mm=list(t), quaternion=list(q))
                ndicapy.ndiCommand(device, "BX:0801")
                peer_bx.append(ndicapy.ndiGetBXTransform(device, bytes([handle])))
                ndicapy.ndiCommand(device, "TX:0801")
                peer_tx.append(ndicapy.ndiGetTXTransform(device, bytes([handle])))
            info = ndicapy.ndiCommand(device, f"PHINF:{handle:02X}0005")
            ndicapy.ndiCommand(device, "TSTOP:")
        finally:
            ndicapy.ndiClose(device)
        ours_bx, ours_tx = [], []
        for reply_format, out in (("bx", ours_bx), ("tx", ours_tx)):
            driver = build(DEVICE, {"name": "polaris", "url": emu.url, "reply_format": reply_format,
                                    "tools": [{"rom": rom, "name": "probe"}]})  # fmt: skip
            driver.connect()
            try:
                for q, t in zip(quats, positions, strict=True):
                    emu.control(tool="probe", position_mm=list(t), quaternion=list(q))
                    tool = driver.read_frame().tool("probe")
                    out.append((*tool.quaternion, *tool.position_mm, tool.error_mm))
                port = driver.port_info(driver.handle_of("probe"))
            finally:
                driver.close()
    # The same float32 values through BX, the same digits through TX.
    assert np.array_equal(np.array(peer_bx), np.array(ours_bx))
    np.testing.assert_allclose(np.array(peer_tx), np.array(ours_tx), atol=1e-12)
    np.testing.assert_allclose(np.array(ours_bx)[:, 4:7], positions, atol=2e-4)
    # PHINF: the part number and port status (occupied, initialized, enabled) both clients see.
    assert info[33:53].strip() == "8700339" and int(info[31:33], 16) == 0x31
    assert port["part_number"] == "8700339" and port["port_status"] == 0x31


def test_ndicapi_version_api_revision_beep_and_handle_commands(rom):
    with _emulator(rom, firmware=SPECTRA_TX, api_revision="G.001.005") as emu:
        assert ndicapy.ndiProbe(emu.url) == ndicapy.NDI_OKAY
        device, handle = _ndicapi_session(emu.url, rom)
        try:
            assert f"Freeze Tag: {SPECTRA_TX}" in ndicapy.ndiVER(device, 0).split("\n")
            assert ndicapy.ndiCommand(device, "APIREV:") == "G.001.005"
            assert ndicapy.ndiCommand(device, "BEEP:2") == "1"
            ndicapy.ndiCommand(device, "PHSR:04")
            assert ndicapy.ndiGetPHSRNumberOfHandles(device) == 1 and ndicapy.ndiGetPHSRHandle(device, 0) == handle
            # Handles cannot be freed while tracking.
            with pytest.raises(OSError, match="0x0c: Command is invalid while in the current mode"):
                ndicapy.ndiCommand(device, f"PHF:{handle:02X}")
            ndicapy.ndiCommand(device, "TSTOP:")
            ndicapy.ndiCommand(device, f"PHF:{handle:02X}")
            ndicapy.ndiCommand(device, "PHSR:00")
            assert ndicapy.ndiGetPHSRNumberOfHandles(device) == 0
            with pytest.raises(OSError, match="0x2b: Requested handle has not been allocated"):
                ndicapy.ndiCommand(device, f"PINIT:{handle:02X}")
        finally:
            ndicapy.ndiClose(device)


def test_faults_reach_each_peer_as_its_own_error_and_sensorbot_reconnects(rom):
    # Reply indices: INIT 0, COMM 1, PHRQ 2, PVWR 3-18 (ndicapi always writes 1 KiB), PINIT 19, PENA 20,
    # TSTART 21, then BX from 22 on.
    faults = [
        {"kind": "bad_checksum", "at": [23]},
        {"kind": "truncate", "at": [25]},
        {"kind": "disconnect", "at": [27], "down_s": 0.3},
        {"kind": "disconnect", "at": [53], "down_s": 0.3},
    ]
    with _emulator(rom, faults) as emu:
        device, handle = _ndicapi_session(emu.url, rom)
        errors = []
        for _ in range(6):
            try:
                ndicapy.ndiCommand(device, "BX:0801")
                errors.append(None)
            except OSError as exc:
                errors.append(str(exc))
        ndicapy.ndiClose(device)
        assert errors[0] is None and errors[2] is None and errors[4] is None
        assert "Bad CRC" in errors[1]
        assert "Device->host communication timeout" in errors[3]
        # The pty vanished under ndicapi. Linux fails a read of it with EIO until its hangup has completed and
        # returns end-of-file after; ndicapi reports the first as a read error, the second as a timeout.
        assert "Serial port read error" in errors[5] or "Device->host communication timeout" in errors[5]
        deadline = time.monotonic() + 10
        while not os.path.exists(emu.url) and time.monotonic() < deadline:
            time.sleep(0.02)
        # The emulator serves again behind the same port name: reply 28 is this INIT.
        device = ndicapy.ndiOpen(emu.url)
        assert ndicapy.ndiCommand(device, "INIT:") == "OKAY"
        ndicapy.ndiClose(device)
        # sensorbot's driver: INIT 29 ... TSTART 50 (12 PVWR chunks), BX 51, 52, then a disconnect.
        driver = PolarisTracker(url=emu.url, timeout_s=0.3, tools=[{"rom": rom, "name": "probe"}])
        driver.connect()
        link = driver.link
        try:
            frames = [driver.read_frame().tool("probe") for _ in range(6)]
        finally:
            driver.close()
    assert all(f.status == "valid" for f in frames)
    assert link.stats.reconnects == 1


def test_out_of_volume_tools_follow_reply_option_0800(rom):
    inside, partly, outside = [0.0, 0.0, -1500.0], [0.0, 0.0, -1000.0], [0.0, 0.0, -600.0]
    with _emulator(rom) as emu:
        for report in (False, True):
            driver = PolarisTracker(url=emu.url, report_out_of_volume=report, tools=[{"rom": rom, "name": "probe"}])
            driver.connect()
            try:
                seen = {}
                for name, where in (("inside", inside), ("partly", partly), ("outside", outside)):
                    emu.control(tool="probe", position_mm=where, quaternion=[1.0, 0.0, 0.0, 0.0])
                    seen[name] = driver.read_frame().tool("probe")
            finally:
                driver.close()
            assert seen["inside"].status == "valid" and not seen["inside"].partially_out_of_volume
            # One marker at z = -1000 + 88 mm lies beyond the near plane (-950 mm); three remain inside.
            assert seen["partly"].status == "valid" and seen["partly"].partially_out_of_volume
            assert seen["outside"].out_of_volume
            assert seen["outside"].status == ("valid" if report else "missing")


def test_driver_tools_from_yaml_are_validated(rom, tmp_path):
    with pytest.raises(ConfigError, match=r"tools\[0\]\.rom.*does not exist"):
        build(DEVICE, {"name": "polaris", "tools": [{"rom": str(tmp_path / "nope.rom")}]})
    bad = tmp_path / "bad.rom"
    bad.write_bytes(b"NDI" + bytes(800))
    with pytest.raises(ConfigError, match=r"tools\[0\]\.rom: .*bad.rom: marker count 0 outside 3..20"):
        build(DEVICE, {"name": "polaris", "tools": [{"rom": str(bad), "name": "x"}]})
    with pytest.raises(ConfigError, match="used twice"):
        build(DEVICE, {"name": "polaris", "tools": [{"rom": rom, "name": "a"}, {"rom": rom, "name": "a"}]})
    with pytest.raises(ConfigError, match="unknown key"):
        build(DEVICE, {"name": "polaris", "tools": [{"rom": rom, "file": "x"}]})


def test_a_malformed_rom_upload_stops_the_driver_with_ndi_error_40(rom, tmp_path):
    with _emulator(rom) as emu:
        driver = PolarisTracker(url=emu.url, tools=[{"rom": rom, "name": "probe"}])
        tools = driver.loaded_tools
        tools[0] = type(tools[0])("probe", rom, b"NDI" + bytes(749), tools[0].definition)
        with pytest.raises(NdiError, match="PINIT of probe: NDI error 40") as err:
            driver.connect()
        assert err.value.code == 0x40
        driver.link.close()


def test_bx_float_layout_is_what_ndicapi_decodes():
    # An independent look at the bytes: ndicapi reads the quaternion, position and error as float32.
    from sensorbot.devices.polaris.codec import ToolFrame, encode_bx

    reply = encode_bx([ToolFrame(1, "valid", (1.0, 0.0, 0.0, 0.0), (1.5, -2.25, -1500.125), 0.25, 0x31, 7)])
    assert struct.unpack_from("<8f", reply, 9) == (1.0, 0.0, 0.0, 0.0, 1.5, -2.25, -1500.125, 0.25)
