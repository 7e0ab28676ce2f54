"""AESOP 1000-style robot emulator (seed §4.4.2): joint-space motion with limits, stop and e-stop.

The commands are those of :mod:`sensorbot.devices.aesop.codec`. The emulator moves all joints along a
straight line in joint space, each at most at its velocity limit, all arriving together; its joint
limits come from the robot model it is given (default: the AESOP 1000 of the kinematics package's
``conf/robot/aesop1000.yaml``, passed in as a node).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sensorbot.devices.aesop.codec import (
    ERR_BAD_ARGUMENTS,
    ERR_BEYOND_LIMITS,
    ERR_ESTOP,
    ERR_UNKNOWN_COMMAND,
    encode_joints,
)
from sensorbot.devices.emulator import EmulatedDevice, emulator
from sensorbot.devices.line_protocol import break_checksum, encode_line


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
            return encode_line(f"OK {int((now - self.start) * 1000)} {encode_joints(q)}")
        if command == "STATUS?":
            state = "ESTOP" if self.estop else "MOVING" if self.moving(now) else "IDLE"
            return encode_line(f"OK {state}")
        if command == "MOVE":
            if self.estop:
                return encode_line(f"ERR {ERR_ESTOP} emergency stop engaged: RESET first")
            try:
                target = np.array([float(w) for w in words[1:]])
            except ValueError:
                return encode_line(f"ERR {ERR_BAD_ARGUMENTS} MOVE needs numbers")
            if target.shape != (self.robot.n_dof,) or not np.all(np.isfinite(target)):
                return encode_line(f"ERR {ERR_BAD_ARGUMENTS} MOVE needs {self.robot.n_dof} joint values")
            lo, hi = self.limits[:, 0], self.limits[:, 1]
            bad = np.flatnonzero((target < lo - 1e-9) | (target > hi + 1e-9))
            if bad.size:
                j = int(bad[0])
                where = f"joint {j + 1} value {target[j]:.6g} outside [{lo[j]:.6g}, {hi[j]:.6g}]"
                return encode_line(f"ERR {ERR_BEYOND_LIMITS} {where}")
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
        return encode_line(f"ERR {ERR_UNKNOWN_COMMAND} unknown command {line!r}")

    def break_checksum(self, message: bytes) -> bytes:
        return break_checksum(message)

    def on_disconnect(self) -> None:
        self._buffer.clear()
