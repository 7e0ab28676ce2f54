"""NDI Polaris driver: setup, tool loading and tracking over the NDI Combined API (seed §4.4.7).

The wire format is described in :mod:`sensorbot.devices.polaris.codec`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Annotated, Any, Literal, TypeVar

from sensorbot.devices.link import DeviceError, LinkParameters, ProtocolError, SerialLink, open_link, with_retries
from sensorbot.devices.ndi_rom import RomError, ToolDefinition, read_rom
from sensorbot.devices.polaris.codec import (
    BAUD_CODES,
    BX_START,
    REPLY_OUT_OF_VOLUME,
    REPLY_TRANSFORMS,
    NdiError,
    ToolFrame,
    TrackerFrame,
    decode_bx_body,
    decode_bx_header,
    decode_reply,
    decode_tx,
    encode_command,
)
from sensorbot.registry import DEVICE
from sensorbot.registry.declare import Doc, declared

log = logging.getLogger(__name__)

R = TypeVar("R")

PVWR_CHUNK = 64
"""Bytes of a tool definition per PVWR command."""


def _command_arrived_damaged(exc: DeviceError) -> bool:
    """``ERROR04``: the tracker received the command with a bad CRC (damaged on the way in); resending is safe."""
    return isinstance(exc, NdiError) and exc.code == 0x04


@dataclass(frozen=True)
class TrackerTool:
    """A tool the driver loads into a port handle: its name and tool definition (ROM file bytes)."""

    name: str
    rom_path: str
    rom: bytes
    definition: ToolDefinition


def load_tools(tools: Sequence[Mapping[str, Any]]) -> list[TrackerTool]:
    """``device.tools`` entries ``{rom: path, name: ...}`` → validated tool definitions.

    Raises ValueError naming ``tools[i]`` and the file when an entry or its ROM is unusable.
    """
    from sensorbot.spectra.readers.base import resolve_path

    loaded: list[TrackerTool] = []
    for i, entry in enumerate(tools):
        where = f"tools[{i}]"
        if not isinstance(entry, Mapping) or "rom" not in entry:
            raise ValueError(f"{where}: expected {{rom: path/to/tool.rom, name: ...}}, got {entry!r}")
        unknown = set(entry) - {"rom", "name"}
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; expected rom and name")
        path = resolve_path(str(entry["rom"]), f"{where}.rom")
        try:
            definition = read_rom(path)
        except RomError as exc:
            raise ValueError(f"{where}.rom: {exc}") from None
        name = str(entry.get("name") or definition.part_number or path.stem)
        if any(t.name == name for t in loaded):
            raise ValueError(f"{where}.name: {name!r} is used twice; tool names must be unique")
        loaded.append(TrackerTool(name, str(path), path.read_bytes(), definition))
    return loaded


@DEVICE.register("polaris")
@declared
class PolarisTracker(LinkParameters):
    """Driver of an NDI Polaris (or its emulator) over any pyserial URL.

    ``connect()`` runs INIT, COMM (switch to ``tracking_baudrate``), frees stale handles (PHSR 01, PHF),
    loads every tool of ``tools`` (``[{rom: path, name: ...}]``: PHRQ a wireless handle, PVWR the ROM
    in 64-byte chunks), PINITs and PENAs every occupied handle (wired tools included) and TSTARTs;
    ``read_frame()`` sends BX (or TX) and returns a :class:`TrackerFrame` whose ``names`` map handles to
    tool names. ``report_out_of_volume`` asks for out-of-volume transforms too (reply option 0800;
    they carry :attr:`ToolFrame.out_of_volume`) instead of MISSING. Replies with a bad checksum,
    truncated or missing replies are retried up to ``retries`` times; a lost port is reopened with
    exponential backoff and the setup sequence rerun (handles may change: use names). ``stale_after_s``
    is when a tool not seen valid is reported stale by :meth:`is_stale`; ``frame_rate_hz`` turns frame
    numbers into the tracker's own timestamps (``TrackerFrame.device_time_s``). The tools are read and
    checked when the driver is built (:attr:`loaded_tools`), so a bad entry or ROM is refused before
    anything connects. The link parameters (``url``, ``timeout_s``, ``retries``, ...) are inherited from
    :class:`~sensorbot.devices.link.LinkParameters`.
    """

    baudrate: Annotated[int, Doc("baud the tracker starts at after power-up")] = 9600
    tracking_baudrate: Annotated[int, Doc("switched to with COMM after INIT")] = 115200
    reply_format: Annotated[Literal["bx", "tx"], Doc("binary (bx) or text (tx) transform replies")] = "bx"
    report_out_of_volume: Annotated[bool, Doc("report out-of-volume poses (flagged) instead of MISSING")] = False
    tools: Sequence[Mapping[str, Any]] = ()
    stale_after_s: Annotated[float, Doc("a tool not seen valid for this long is stale")] = 0.5
    frame_rate_hz: Annotated[float, Doc("frame number / rate = the tracker's own time")] = 60.0
    link: SerialLink | None = field(init=False, default=None, repr=False)
    handles: list[int] = field(init=False, default_factory=list, repr=False)
    names: dict[int, str] = field(init=False, default_factory=dict, repr=False)
    last_valid_s: dict[int, float] = field(init=False, default_factory=dict, repr=False)
    retried: int = field(init=False, default=0, repr=False)

    def check_relations(self) -> None:
        super().check_relations()
        if self.tracking_baudrate not in BAUD_CODES.values():
            raise ValueError(
                f"tracking_baudrate {self.tracking_baudrate} is not an NDI rate: {sorted(BAUD_CODES.values())}"
            )
        self.loaded_tools  # noqa: B018 - reading the ROMs refuses a bad tools entry when built, not at connect()

    @cached_property
    def loaded_tools(self) -> list[TrackerTool]:
        """The tools of ``tools`` with their ROMs read and checked (see :func:`load_tools`)."""
        return load_tools(self.tools)

    @property
    def reply_option(self) -> str:
        """The BX/TX reply option: transforms, and out-of-volume ones too with ``report_out_of_volume``."""
        return f"{REPLY_TRANSFORMS | (REPLY_OUT_OF_VOLUME if self.report_out_of_volume else 0):04X}"

    def connect(self) -> None:
        self.link = open_link(self.settings, self.baudrate)
        self._setup()

    def _setup(self) -> None:
        assert self.link is not None
        self.link.set_baudrate(self.baudrate)
        self.command("INIT")
        code = {v: k for k, v in BAUD_CODES.items()}[self.tracking_baudrate]
        self.command("COMM", f"{code}0000")
        self.link.set_baudrate(self.tracking_baudrate)
        for handle in self._port_handles("01"):
            self.command("PHF", f"{handle:02X}")
        names: dict[int, str] = {}
        for tool in self.loaded_tools:
            handle = int(self.command("PHRQ", "*********1****")[:2], 16)
            padded = tool.rom + bytes(-len(tool.rom) % PVWR_CHUNK)
            for address in range(0, len(padded), PVWR_CHUNK):
                self.command("PVWR", f"{handle:02X}{address:04X}{padded[address : address + PVWR_CHUNK].hex().upper()}")
            names[handle] = tool.name
        for handle in self._port_handles("02"):
            try:
                self.command("PINIT", f"{handle:02X}")
            except NdiError as exc:
                name = names.get(handle, f"port handle {handle:02X}")
                raise NdiError(exc.code, f"PINIT of {name}") from None
        for handle in self._port_handles("03"):
            self.command("PENA", f"{handle:02X}D")
        self.handles = self._port_handles("04")
        self.names = {h: names.get(h, f"port{h:02X}") for h in self.handles}
        self.command("TSTART")

    def _port_handles(self, option: str) -> list[int]:
        text = self.command("PHSR", option)
        count = int(text[:2], 16)
        return [int(text[2 + 5 * i : 4 + 5 * i], 16) for i in range(count)]

    def handle_of(self, name: str) -> int:
        """The port handle tool ``name`` is loaded in (after :meth:`connect`)."""
        for handle, known in self.names.items():
            if known == name:
                return handle
        raise KeyError(f"no tool named {name!r}; loaded: {sorted(self.names.values())}")

    def port_info(self, handle: int) -> dict[str, Any]:
        """PHINF of ``handle``: tool type, manufacturer, revision, serial number, port status, part number."""
        text = self.command("PHINF", f"{handle:02X}0005")
        if text.startswith("UNOCCUPIED"):
            return {"handle": handle, "occupied": False}
        return {
            "handle": handle,
            "occupied": True,
            "tool_type": text[0:8],
            "manufacturer": text[8:20].strip(),
            "revision": text[20:23],
            "serial_number": text[23:31],
            "port_status": int(text[31:33], 16),
            "part_number": text[33:53].strip(),
        }

    def command(self, command: str, params: str = "") -> str:
        """Send one text command and return its reply text, resending it while the reply is damaged or missing.

        A lost port is raised, not reopened: the setup sequence is made of commands, and reopening
        in one of them would rerun the setup from within itself. :meth:`read_frame` reopens.
        """
        return self._exchange(command, params, self._read_text, reconnect=False)

    def _exchange(self, command: str, params: str, read: Callable[[], R], reconnect: bool = True) -> R:
        assert self.link is not None, "call connect() first"
        link = self.link

        def once() -> R:
            link.write(encode_command(command, params))
            return read()

        return with_retries(
            link,
            once,
            f"{command} {params}",
            self.retries,
            reconnect=reconnect,
            restore=self._setup,
            retryable=_command_arrived_damaged,
            on_retry=self._count_retry,
        )

    def _count_retry(self, exc: DeviceError) -> None:
        self.retried += 1

    def _read_text(self) -> str:
        assert self.link is not None
        return decode_reply(self.link.read_until(b"\r"))

    def _read_binary(self) -> tuple[list[ToolFrame], int]:
        assert self.link is not None
        header = self.link.read_exact(6)
        if header[:2] != BX_START:
            if header.startswith(b"ERROR"):
                decode_reply(header + self.link.read_until(b"\r"))
            raise ProtocolError(f"expected a BX reply, got {header!r}")
        length = decode_bx_header(header)
        return decode_bx_body(self.link.read_exact(length + 2))

    def read_frame(self) -> TrackerFrame:
        """The tracker's current frame; reconnects and re-runs the setup if the port went away."""
        if self.reply_format == "bx":
            tools, status = self._exchange("BX", self.reply_option, self._read_binary)
        else:
            tools, status = decode_tx(self._exchange("TX", self.reply_option, self._read_text))
        now = time.monotonic()
        for tool in tools:
            if tool.status == "valid":
                self.last_valid_s[tool.handle] = now
        return TrackerFrame({t.handle: t for t in tools}, status, now, self.frame_rate_hz, dict(self.names))

    def is_stale(self, handle: int, now: float | None = None) -> bool:
        """True if ``handle`` has not been seen valid within ``stale_after_s`` seconds."""
        seen = self.last_valid_s.get(handle)
        now = time.monotonic() if now is None else now
        return seen is None or now - seen > self.stale_after_s

    def close(self) -> None:
        if self.link is not None:
            try:
                if self.link.is_open:
                    self.command("TSTOP")
            except DeviceError:
                log.debug("TSTOP on close failed; closing anyway")
            self.link.close()
            self.link = None
