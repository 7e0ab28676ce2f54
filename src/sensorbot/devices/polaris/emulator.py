"""NDI Polaris emulator: the tracker's state machine over the NDI Combined API (seed §4.4.7).

The wire format is described in :mod:`sensorbot.devices.polaris.codec`.

Emulated commands (:class:`PolarisEmulator`), in the order scikit-surgerynditracker and ndicapi send
them for passive tools — ``INIT``; ``COMM`` (baud, data bits, parity, stop bits, handshake); ``VER``
(types 0 and 4; type 0 carries the ``Freeze Tag:`` line clients read the firmware from); ``APIREV``;
``PHSR`` (options 00-04); ``PHF`` (free a handle); ``PHRQ`` (request a wireless handle: 14-character
device/system/tool-type/port/dummy pattern, ``*`` = any); ``PVWR`` (write 64 bytes of a tool definition
at an address that is a multiple of 64, below 1024); ``PINIT`` (the uploaded definition is parsed here:
a malformed one answers ``ERROR40``, see :mod:`sensorbot.devices.ndi_rom`; its marker geometry selects
the tool in the emulated world it tracks); ``PENA`` (priority S, D or B); ``PDIS``; ``PHINF`` (options
0001 tool type/manufacturer/revision/serial/port status, 0002 current test, 0004 part number, 0008
accessories, 0010 marker type, 0020 port location, 0040 GPIO); ``TSTART`` (frames count from 1 at
TSTART, so option 80, "reset the frame counter", changes nothing); ``TSTOP``; ``TX`` and ``BX``
(reply options 0001 transforms and 0800 out-of-volume transforms too); ``BEEP`` (1-9 beeps, reply
``1``).

Not emulated (``ERROR01``, as a Polaris that lacks the command answers): stray-marker and marker-detail
reply options (TX/BX 0002, 0004, 0008, 1000; answered ``ERROR23``), the diagnostic and legacy commands
(``IRCHK``, ``IRED``, ``GX``, ``PSTAT``, ``SSTAT``, ``LED``, ``VSEL``, ``SFLIST``, ``3D``), user
parameters (``GET``/``SET``/``GETINFO``: Vega-era; ndicapi's probe falls back to ``VER`` on an error),
and the serial-break ``RESET`` (a pseudo-terminal carries no break). They are not sent by the peers
this emulator is tested against, and their reply layouts could not be checked against a client.

The emulated world: tools are wired (a ``handle``, tracked as a point), or passive, defined by a ROM file
(``rom``) or by ``markers_mm``; a PVWR-uploaded definition tracks the passive tool of the same marker
geometry (sorted inter-marker distances within 0.5 mm), and a definition matching nothing stays
MISSING, like a tool that is not in the room. A tool hidden from the cameras (``visible: false`` or a
``missing_s`` interval) is MISSING. ``volume_mm`` (an axis-aligned box approximating the Polaris
Spectra pyramid, tracker frame, mm; null: no limit) sets the out-of-volume bits: with some markers
outside, the tool is reported with bit 0x80; with fewer than its minimum markers inside, bit 0x40 and —
unless reply option 0800 asked for out-of-volume transforms — MISSING. Frames advance at
``frame_rate_hz`` (60 Hz) from TSTART. ``SIMPOSE <h> x y z q0 qx qy qz`` (not NDI) moves the tool a
handle tracks; :meth:`PolarisEmulator.control` moves/hides tools by name out of band
(:meth:`sensorbot.devices.emulator.EmulatorProcess.control`) while a peer owns the port.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.ndi_rom import RomError, ToolDefinition, parse_rom, read_rom, same_geometry
from sensorbot.devices.polaris.codec import (
    BAUD_CODES,
    BX_START,
    PORT_ENABLED,
    PORT_INITIALIZED,
    PORT_OCCUPIED,
    PORT_OUT_OF_VOLUME,
    PORT_PARTIALLY_OUT_OF_VOLUME,
    REPLY_OUT_OF_VOLUME,
    REPLY_TRANSFORMS,
    NdiError,
    ToolFrame,
    decode_command,
    encode_bx,
    encode_reply,
    encode_tx,
)

log = logging.getLogger(__name__)

SROM_BYTES = 1024
DEFAULT_VOLUME_MM = ((-650.0, 650.0), (-750.0, 750.0), (-2400.0, -950.0))


@dataclass
class EmulatedTool:
    """A tool in front of the emulated cameras.

    Wired tools have a ``handle`` (the port they are plugged into, occupied from power-up) and are
    tracked as a point; passive tools have a geometry, from a ROM file (``rom``) or ``markers_mm``, and
    are tracked through the handle whose uploaded definition has that geometry. Pose: ``position_mm``,
    unit quaternion q0 qx qy qz, optional circular motion in the tracker's x-y plane; ``visible`` false
    or a ``missing_s`` interval (s since the emulator started) hides the tool from the cameras.
    """

    handle: int | None = None
    name: str = ""
    rom: str | None = None
    markers_mm: Sequence[Sequence[float]] | None = None
    position_mm: Sequence[float] = (0.0, 0.0, -1500.0)
    quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    motion_radius_mm: float = 0.0
    motion_hz: float = 0.0
    missing_s: Sequence[Sequence[float]] = field(default_factory=list)
    error_mm: float = 0.12
    visible: bool = True
    definition: ToolDefinition | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.rom is not None:
            self.definition = read_rom(self.rom)
        elif self.markers_mm is not None:
            self.definition = ToolDefinition(np.asarray(self.markers_mm, dtype=float))
        if self.handle is None and self.definition is None:
            raise ValueError(f"emulated tool {self.name or '?'}: give a wired 'handle' or a passive 'rom'/'markers_mm'")
        self.name = self.name or (f"port{self.handle:02X}" if self.handle is not None else "tool")

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(unit quaternion q0 qx qy qz, position mm) at ``t`` s since the emulator started."""
        phase = 2 * np.pi * self.motion_hz * t
        x, y, z = self.position_mm
        position = np.array([x + self.motion_radius_mm * np.cos(phase), y + self.motion_radius_mm * np.sin(phase), z])
        q = np.asarray(self.quaternion, dtype=float)
        return q / np.linalg.norm(q), position

    def seen(self, t: float) -> bool:
        return self.visible and not any(lo <= t < hi for lo, hi in self.missing_s)

    def markers_in_tracker(self, quaternion: np.ndarray, position: np.ndarray) -> np.ndarray:
        """Marker positions (n, 3) in the tracker frame, mm; the origin alone for a wired tool."""
        from scipy.spatial.transform import Rotation

        local = np.zeros((1, 3)) if self.definition is None else self.definition.markers_mm
        q0, qx, qy, qz = quaternion
        return Rotation.from_quat([qx, qy, qz, q0]).apply(local) + position


@dataclass
class _PortHandle:
    handle: int
    tool: EmulatedTool | None = None
    wired: bool = False
    srom: bytearray = field(default_factory=lambda: bytearray(SROM_BYTES))
    written: bool = False
    definition: ToolDefinition | None = None
    initialized: bool = False
    enabled: bool = False

    @property
    def occupied(self) -> bool:
        return self.wired or self.written

    def status(self) -> int:
        return PORT_OCCUPIED * self.occupied | PORT_INITIALIZED * self.initialized | PORT_ENABLED * self.enabled


def _reply_option(params: str, allowed: int) -> int:
    """The 4-hex reply option of TX/BX/PHINF (default 0001); ERROR23 for bits this emulator does not produce."""
    if not params:
        return REPLY_TRANSFORMS
    try:
        option = int(params[:4], 16)
    except ValueError:
        raise NdiError(0x07) from None
    if len(params) != 4:
        raise NdiError(0x07)
    if option & ~allowed:
        raise NdiError(0x23)
    return option


@emulator("polaris")
class PolarisEmulator(EmulatedDevice):
    """State machine of a Polaris: setup mode → (PHRQ, PVWR, PINIT, PENA) → TSTART tracking at ``frame_rate_hz``.

    ``firmware`` is the ``Freeze Tag`` of ``VER 0`` (clients pick BX or TX by it), ``max_wireless``
    the number of handles PHRQ can allocate. See the module docstring for the commands.
    """

    def __init__(
        self,
        tools: Sequence[Mapping[str, Any]] = ({"handle": 1},),
        frame_rate_hz: float = 60.0,
        volume_mm: Sequence[Sequence[float]] | None = DEFAULT_VOLUME_MM,
        firmware: str = "Polaris Vicra Rev 007",
        serial_number: str = "P9-00042",
        api_revision: str = "G.001.004",
        max_wireless: int = 9,
    ) -> None:
        self.world = [EmulatedTool(**t) for t in tools]
        self.frame_rate_hz = frame_rate_hz
        self.volume = None if volume_mm is None else np.asarray(volume_mm, dtype=float)
        self.firmware = firmware
        self.serial_number = serial_number
        self.api_revision = api_revision
        self.max_wireless = max_wireless
        self.start = time.monotonic()
        self.tracking_since: float | None = None
        self.initialized = False
        self.beeps = 0
        self.handles: dict[int, _PortHandle] = {}
        self._plug_wired()
        self._buffer = bytearray()

    def _plug_wired(self) -> None:
        self.handles = {t.handle: _PortHandle(t.handle, t, wired=True) for t in self.world if t.handle is not None}

    # ------------------------------------------------------------------------------------ transport
    def feed(self, data: bytes, now: float) -> list[bytes]:
        self._buffer += data
        replies = []
        while (end := self._buffer.find(b"\r")) >= 0:
            line = bytes(self._buffer[: end + 1])
            del self._buffer[: end + 1]
            try:
                replies.append(self._handle(*decode_command(line), now))
            except NdiError as exc:
                replies.append(encode_reply(f"ERROR{exc.code:02X}"))
        return replies

    def break_checksum(self, message: bytes) -> bytes:
        damaged = bytearray(message)
        if message.startswith(BX_START):
            damaged[-1] ^= 0x5A
        else:
            # Replace the first CRC hex digit by a different hex digit: framing stays valid.
            damaged[-5] = ord("0") if damaged[-5] != ord("0") else ord("1")
        return bytes(damaged)

    def on_disconnect(self) -> None:
        self._buffer.clear()

    def control(self, message: Mapping[str, Any], now: float) -> dict[str, Any]:
        """The world, out of band: ``{"tool": name, "position_mm": .., "quaternion": .., "visible": ..}``.

        Returns the emulator's clock at that moment: ``t`` (its monotonic s) and ``frame`` (the frame
        number a TX/BX would report now; None when not tracking).
        """
        if "tool" in message:
            name = message["tool"]
            tool = next((t for t in self.world if name in (t.name, t.handle)), None)
            if tool is None:
                raise ValueError(f"no emulated tool {name!r}; tools: {[t.name for t in self.world]}")
            for key in ("position_mm", "quaternion", "visible"):
                if key in message:
                    setattr(tool, key, message[key])
            if "position_mm" in message:
                tool.motion_radius_mm = 0.0
        return {"t": now, "frame": self._frame_number(now) if self.tracking_since is not None else None}

    # ------------------------------------------------------------------------------------- frames
    def _frame_number(self, now: float) -> int:
        assert self.tracking_since is not None
        return int((now - self.tracking_since) * self.frame_rate_hz) + 1

    def _tool_frame(self, port: _PortHandle, t: float, frame: int, report_oov: bool) -> ToolFrame:
        status = port.status()
        if not port.enabled:
            return ToolFrame(port.handle, "disabled")
        tool = port.tool
        if tool is None or not tool.seen(t):
            return ToolFrame(port.handle, "missing", port_status=status, frame=frame)
        q, position = tool.pose(t)
        if self.volume is not None:
            markers = tool.markers_in_tracker(q, position)
            inside = np.all((markers >= self.volume[:, 0]) & (markers <= self.volume[:, 1]), axis=1)
            needed = 1 if tool.definition is None else tool.definition.min_markers
            if not inside.all():
                status |= PORT_PARTIALLY_OUT_OF_VOLUME if inside.any() else 0
            if inside.sum() < needed:
                status |= PORT_OUT_OF_VOLUME
                if not report_oov:
                    return ToolFrame(port.handle, "missing", port_status=status, frame=frame)
        return ToolFrame(port.handle, "valid", tuple(q), tuple(position), tool.error_mm, status, frame)  # type: ignore[arg-type]

    def _frames(self, now: float, report_oov: bool) -> list[ToolFrame]:
        frame = self._frame_number(now)
        ports = [p for _, p in sorted(self.handles.items()) if p.initialized]
        return [self._tool_frame(p, now - self.start, frame, report_oov) for p in ports]

    # ----------------------------------------------------------------------------------- commands
    def _port(self, params: str) -> _PortHandle:
        try:
            handle = int(params[:2], 16)
        except ValueError:
            raise NdiError(0x08) from None
        if len(params) < 2 or handle not in self.handles:
            raise NdiError(0x2B)
        return self.handles[handle]

    def _setup_mode(self) -> None:
        if self.tracking_since is not None:
            raise NdiError(0x0C)

    def _handle(self, command: str, params: str, now: float) -> bytes:
        if command == "INIT":
            self.initialized, self.tracking_since = True, None
            self._plug_wired()
            return encode_reply("OKAY")
        if command == "COMM":
            if (
                len(params) != 5
                or not params.isdigit()
                or int(params[0]) not in BAUD_CODES
                or params[1] not in "01"
                or params[2] not in "012"
                or params[3] not in "01"
                or params[4] not in "01"
            ):
                raise NdiError(0x06)
            return encode_reply("OKAY")
        handler = self._COMMANDS.get(command)
        if handler is None:
            raise NdiError(0x01)
        if command not in ("VER", "APIREV", "BEEP") and not self.initialized:
            raise NdiError(0x0C)
        reply = handler(self, params.strip(), now)
        return reply if isinstance(reply, bytes) else encode_reply(reply)

    def _ver(self, params: str, now: float) -> str:
        kind = params or "0"
        if kind == "0":
            return "\n".join(
                [
                    "Polaris Control Firmware (sensorbot emulator)",
                    f"NDI S/N: {self.serial_number}",
                    "Characterization Date: 2026-01-01",
                    f"Freeze Tag: {self.firmware}",
                    "Freeze Date: 2026-01-01",
                    "(C) Northern Digital Inc.",
                    "",
                ]
            )
        if kind == "4":
            return self.firmware
        raise NdiError(0x23)

    def _apirev(self, params: str, now: float) -> str:
        return self.api_revision

    def _beep(self, params: str, now: float) -> str:
        if not params.isdigit() or not 1 <= int(params) <= 9:
            raise NdiError(0x23)
        self.beeps += int(params)
        return "1"

    def _phsr(self, params: str, now: float) -> str:
        try:
            option = int(params or "0", 16)
        except ValueError:
            raise NdiError(0x07) from None
        wanted = {
            0: lambda p: True,
            1: lambda p: False,
            2: lambda p: p.occupied and not p.initialized,
            3: lambda p: p.initialized and not p.enabled,
            4: lambda p: p.enabled,
        }.get(option)
        if wanted is None:
            raise NdiError(0x07)
        chosen = [p for _, p in sorted(self.handles.items()) if wanted(p)]
        return f"{len(chosen):02X}" + "".join(f"{p.handle:02X}{p.status():03X}" for p in chosen)

    def _phrq(self, params: str, now: float) -> str:
        self._setup_mode()
        # Hardware device (8), system type (1), tool type (1), port (2), dummy tool (2); '*' = any.
        if len(params) != 14:
            raise NdiError(0x07)
        if params[9] not in "*1":
            raise NdiError(0x2F)  # only wireless tool requests: wired tools occupy their port at power-up
        wireless = [p for p in self.handles.values() if not p.wired]
        if len(wireless) >= self.max_wireless:
            raise NdiError(0x2D)
        handle = next(h for h in range(1, 0x100) if h not in self.handles)
        self.handles[handle] = _PortHandle(handle)
        return f"{handle:02X}"

    def _phf(self, params: str, now: float) -> str:
        self._setup_mode()
        del self.handles[self._port(params).handle]
        return "OKAY"

    def _pvwr(self, params: str, now: float) -> str:
        self._setup_mode()
        port = self._port(params)
        if port.wired or port.initialized:
            raise NdiError(0x0C)
        try:
            address = int(params[2:6], 16)
            chunk = bytes.fromhex(params[6:])
        except ValueError:
            raise NdiError(0x07) from None
        if len(params) != 6 + 128:
            raise NdiError(0x07)
        if address % 64 or address + 64 > SROM_BYTES:
            raise NdiError(0x23)
        port.srom[address : address + 64] = chunk
        port.written = True
        return "OKAY"

    def _pinit(self, params: str, now: float) -> str:
        self._setup_mode()
        port = self._port(params)
        if not port.wired:
            if not port.written:
                raise NdiError(0x0D)
            try:
                port.definition = parse_rom(
                    bytes(port.srom), f"tool definition uploaded to port handle {port.handle:02X}"
                )
            except RomError as exc:
                log.warning("PINIT %02X: %s", port.handle, exc)
                raise NdiError(0x40) from None
            port.tool = next(
                (
                    t
                    for t in self.world
                    if t.handle is None
                    and t.definition is not None
                    and same_geometry(t.definition.markers_mm, port.definition.markers_mm)
                ),
                None,
            )
        port.initialized = True
        return "OKAY"

    def _pena(self, params: str, now: float) -> str:
        self._setup_mode()
        port = self._port(params)
        if params[2:3].upper() not in ("S", "D", "B") or len(params) != 3:
            raise NdiError(0x09)
        if not port.initialized:
            raise NdiError(0x0E)
        port.enabled = True
        return "OKAY"

    def _pdis(self, params: str, now: float) -> str:
        self._setup_mode()
        port = self._port(params)
        if not port.enabled:
            raise NdiError(0x0F)
        port.enabled = False
        return "OKAY"

    def _phinf(self, params: str, now: float) -> str:
        port = self._port(params)
        option = _reply_option(params[2:], 0x007F)
        if not port.occupied:
            return "UNOCCUPIED"
        definition = port.definition or (port.tool.definition if port.tool is not None else None)
        main = definition.main_type if definition else 1
        parts = []
        if option & 0x0001:
            manufacturer = (definition.manufacturer if definition else "NDI")[:12].ljust(12)
            revision = definition.revision if definition else 0
            parts.append(f"{main:02X}000000{manufacturer}{revision:03d}{0:08X}{port.status() & 0xFF:02X}")
        if option & 0x0002:
            parts.append("00000000")
        if option & 0x0004:
            parts.append((definition.part_number if definition else "")[:20].ljust(20))
        if option & 0x0008:
            parts.append("00")
        if option & 0x0010:
            parts.append(f"{definition.marker_type if definition else 0:02X}")
        if option & 0x0020:
            # Hardware device (8), system type (1), tool type (1: wireless), port number (2), channel (2).
            parts.append(f"{0:08X}0{0 if port.wired else 1}{port.handle:02d}00")
        if option & 0x0040:
            parts.append("00")
        return "".join(parts)

    def _tstart(self, params: str, now: float) -> str:
        self._setup_mode()
        if params not in ("", "80"):
            raise NdiError(0x23)
        self.tracking_since = now
        return "OKAY"

    def _tstop(self, params: str, now: float) -> str:
        self.tracking_since = None
        return "OKAY"

    def _simpose(self, params: str, now: float) -> str:
        # Emulator only (not NDI): the world moves the tool that handle HH tracks to x y z (mm), q0 qx qy qz.
        try:
            handle, *values = params.split()
            tool = self.handles[int(handle, 16)].tool
            x, y, z, *q = (float(v) for v in values)
        except (ValueError, KeyError):
            raise NdiError(0x07) from None
        if len(q) != 4 or tool is None:
            raise NdiError(0x07)
        tool.position_mm, tool.quaternion, tool.motion_radius_mm = (x, y, z), tuple(q), 0.0
        return "OKAY"

    def _tx(self, params: str, now: float) -> str:
        option = _reply_option(params.strip(), REPLY_TRANSFORMS | REPLY_OUT_OF_VOLUME)
        if self.tracking_since is None:
            raise NdiError(0x0C)
        return encode_tx(self._frames(now, bool(option & REPLY_OUT_OF_VOLUME)))

    def _bx(self, params: str, now: float) -> bytes:
        option = _reply_option(params.strip(), REPLY_TRANSFORMS | REPLY_OUT_OF_VOLUME)
        if self.tracking_since is None:
            raise NdiError(0x0C)
        return encode_bx(self._frames(now, bool(option & REPLY_OUT_OF_VOLUME)))

    _COMMANDS = {
        "VER": _ver,
        "APIREV": _apirev,
        "BEEP": _beep,
        "PHSR": _phsr,
        "PHRQ": _phrq,
        "PHF": _phf,
        "PVWR": _pvwr,
        "PINIT": _pinit,
        "PENA": _pena,
        "PDIS": _pdis,
        "PHINF": _phinf,
        "TSTART": _tstart,
        "TSTOP": _tstop,
        "SIMPOSE": _simpose,
        "TX": _tx,
        "BX": _bx,
    }
