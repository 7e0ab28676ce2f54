"""AESOP 1000-style positioning robot (seed §4.4.2, §5.6.2.1): driver and emulator.

The seed's AESOP ran a custom control system whose protocol is not public, so the driver speaks
:mod:`sensorbot.devices.line_protocol` behind an interface (joint feedback, move with limits, stop,
emergency stop, status) that a real controller's protocol can replace.

Commands: ``INFO?`` (model, number of joints), ``LIMITS?`` (lower/upper per joint), ``VLIM?``
(velocity limits, rad/s or mm/s), ``J?`` (device time in ms, then the joint values), ``STATUS?``
(``IDLE``, ``MOVING`` or ``ESTOP``), ``MOVE <q1> … <qn>``, ``STOP``, ``ESTOP``, ``RESET``.
Errors: 1 unknown command, 2 joint beyond its limits, 3 bad arguments, 5 emergency stop engaged.

The emulator moves all joints along a straight line in joint space, each at most at its velocity
limit, all arriving together; its joint limits come from the robot model it is given (default: the
AESOP 1000 of the kinematics package's ``conf/robot/aesop1000.yaml``, passed in as a node).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.line_protocol import DeviceRefused, break_checksum, decode_reply, encode_line
from sensorbot.devices.link import DeviceDisconnected, DeviceError, DeviceTimeout, ProtocolError, SerialLink, open_link
from sensorbot.registry import DEVICE

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------------- emulator


@emulator("aesop")
class AesopEmulator(EmulatedDevice):
    """Joint-space motion of a DH robot with joint and velocity limits, stop and e-stop."""

    def __init__(
        self,
        robot: Mapping[str, Any],
        velocity_limits: Sequence[float] | None = None,
        initial_joints: Sequence[float] | None = None,
        model: str = "AESOP1000",
    ) -> None:
        # The kinematics package's parser directly, not the registry: that would import every component
        # module (MLflow, scikit-learn, ...) and cost the emulator process seconds at start.
        from sensorbot.kinematics.robot_model import robot_from_node

        node = dict(robot)
        if node.get("name") != "dh":
            raise ValueError(f"robot: the emulator needs a 'dh' robot node, got name {node.get('name')!r}")
        self.robot = robot_from_node(
            node.get("convention", "standard"),
            node.get("joints", []),
            node.get("units"),
            node.get("base"),
            node.get("tool"),
            node.get("label", "robot"),
            node.get("first_index", 1),
        )
        self.limits = self.robot.limits
        n = self.robot.n_dof
        default_v = [50.0 if t == "prismatic" else 0.8 for t in self.robot.joint_types]
        self.velocity = np.asarray(velocity_limits if velocity_limits is not None else default_v, dtype=float)
        if self.velocity.shape != (n,) or np.any(self.velocity <= 0):
            raise ValueError(f"velocity_limits needs {n} positive values")
        q0 = self.limits.mean(axis=1) if initial_joints is None else np.asarray(initial_joints, dtype=float)
        self.model = model
        self.start = time.monotonic()
        self._from = self._to = q0
        self._t0 = self._t1 = self.start
        self.estop = False
        self._buffer = bytearray()

    def joints(self, now: float) -> np.ndarray:
        if now >= self._t1 or self._t1 <= self._t0:
            return self._to.copy()
        fraction = (now - self._t0) / (self._t1 - self._t0)
        return self._from + fraction * (self._to - self._from)

    def moving(self, now: float) -> bool:
        return now < self._t1

    def _hold(self, now: float) -> None:
        self._from = self._to = self.joints(now)
        self._t0 = self._t1 = now

    def feed(self, data: bytes, now: float) -> list[bytes]:
        self._buffer += data
        replies = []
        while (end := self._buffer.find(b"\r")) >= 0:
            line = bytes(self._buffer[:end]).decode("ascii", errors="replace").split("*", 1)[0].strip()
            del self._buffer[: end + 1]
            replies.append(self._handle(line, now))
        return replies

    def _handle(self, line: str, now: float) -> bytes:
        words = line.split()
        command = words[0].upper() if words else ""
        fmt = " ".join
        if command == "INFO?":
            return encode_line(f"OK {self.model} {self.robot.n_dof}")
        if command == "LIMITS?":
            return encode_line(f"OK {fmt(f'{v:.9g}' for v in self.limits.ravel())}")
        if command == "VLIM?":
            return encode_line(f"OK {fmt(f'{v:.9g}' for v in self.velocity)}")
        if command == "J?":
            q = self.joints(now)
            return encode_line(f"OK {int((now - self.start) * 1000)} {fmt(f'{v:.9f}' for v in q)}")
        if command == "STATUS?":
            state = "ESTOP" if self.estop else "MOVING" if self.moving(now) else "IDLE"
            return encode_line(f"OK {state}")
        if command == "MOVE":
            if self.estop:
                return encode_line("ERR 5 emergency stop engaged: RESET first")
            try:
                target = np.array([float(w) for w in words[1:]])
            except ValueError:
                return encode_line("ERR 3 MOVE needs numbers")
            if target.shape != (self.robot.n_dof,) or not np.all(np.isfinite(target)):
                return encode_line(f"ERR 3 MOVE needs {self.robot.n_dof} joint values")
            lo, hi = self.limits[:, 0], self.limits[:, 1]
            bad = np.flatnonzero((target < lo - 1e-9) | (target > hi + 1e-9))
            if bad.size:
                j = int(bad[0])
                return encode_line(f"ERR 2 joint {j + 1} value {target[j]:.6g} outside [{lo[j]:.6g}, {hi[j]:.6g}]")
            current = self.joints(now)
            duration = float(np.max(np.abs(target - current) / self.velocity))
            self._from, self._to, self._t0, self._t1 = current, target, now, now + duration
            return encode_line("OK")
        if command == "STOP":
            self._hold(now)
            return encode_line("OK")
        if command == "ESTOP":
            self._hold(now)
            self.estop = True
            return encode_line("OK")
        if command == "RESET":
            self.estop = False
            return encode_line("OK")
        return encode_line(f"ERR 1 unknown command {line!r}")

    def break_checksum(self, message: bytes) -> bytes:
        return break_checksum(message)

    def on_disconnect(self) -> None:
        self._buffer.clear()


# --------------------------------------------------------------------------------------------- driver


@DEVICE.register("aesop")
class AesopRobot:
    """Driver of the AESOP-style robot: joint feedback, limited moves, stop, e-stop, status."""

    def __init__(
        self,
        url: str = "",
        timeout_s: float = 0.5,
        retries: int = 3,
        reconnect_attempts: int = 8,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
    ) -> None:
        self.url = url
        self.timeout_s = timeout_s
        self.retries = retries
        self.reconnect_attempts = reconnect_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.link: SerialLink | None = None
        self.model = ""
        self.n_joints = 0
        self.limits = np.empty((0, 2))
        self.velocity_limits = np.empty(0)

    def connect(self) -> None:
        self.link = open_link(self)
        model, n = self.command("INFO?").split()
        self.model, self.n_joints = model, int(n)
        self.limits = np.array(self.command("LIMITS?").split(), dtype=float).reshape(self.n_joints, 2)
        self.velocity_limits = np.array(self.command("VLIM?").split(), dtype=float)

    def command(self, text: str) -> str:
        """One checked command; damaged or lost replies are retried, a lost port reopened once.

        Only idempotent commands are retried blindly; a MOVE is idempotent too (same target).
        """
        assert self.link is not None, "call connect() first"
        last: DeviceError | None = None
        reconnected = False
        for _ in range(self.retries + 1):
            try:
                self.link.write(encode_line(text))
                return decode_reply(self.link.read_until(b"\r"))
            except (ProtocolError, DeviceTimeout) as exc:
                last = exc
                time.sleep(min(0.02, self.timeout_s))
                self.link.discard_input()
            except DeviceDisconnected as exc:
                if reconnected:
                    raise
                last, reconnected = exc, True
                self.link.reconnect()
        raise DeviceTimeout(f"{text}: no valid reply after {self.retries + 1} tries ({last})")

    def joints(self) -> tuple[float, np.ndarray]:
        """(device time in s, joint values in rad/mm)."""
        values = self.command("J?").split()
        return int(values[0]) / 1000.0, np.array(values[1:], dtype=float)

    def status(self) -> str:
        return self.command("STATUS?")

    def move_to(self, joints: Sequence[float] | np.ndarray, wait: bool = True, timeout_s: float = 60.0) -> None:
        """Move to ``joints``; :class:`DeviceRefused` if beyond limits or e-stopped."""
        q = np.asarray(joints, dtype=float)
        if q.shape != (self.n_joints,):
            raise ValueError(f"move_to needs {self.n_joints} joint values, got shape {q.shape}")
        self.command("MOVE " + " ".join(f"{v:.9f}" for v in q))
        if wait:
            self.wait_until_idle(timeout_s)

    def wait_until_idle(self, timeout_s: float = 60.0, poll_s: float = 0.005) -> None:
        deadline = time.monotonic() + timeout_s
        while (state := self.status()) == "MOVING":
            if time.monotonic() > deadline:
                raise DeviceTimeout(f"robot still moving after {timeout_s} s")
            time.sleep(poll_s)
        if state == "ESTOP":
            raise DeviceRefused(5, "emergency stop engaged")

    def stop(self) -> None:
        self.command("STOP")

    def emergency_stop(self) -> None:
        self.command("ESTOP")

    def reset(self) -> None:
        self.command("RESET")

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None
