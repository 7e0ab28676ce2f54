"""AESOP 1000-style robot driver (seed §4.4.2): joint feedback, limited moves, stop, e-stop, status.

The driver's interface is one a real controller's protocol can replace; the commands it sends are
those of :mod:`sensorbot.devices.aesop.codec`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import field

import numpy as np

from sensorbot.devices.aesop.codec import ERR_ESTOP, encode_joints
from sensorbot.devices.line_protocol import DeviceRefused, decode_reply, encode_line
from sensorbot.devices.link import DeviceTimeout, LinkParameters, SerialLink, open_link, with_retries
from sensorbot.registry import DEVICE
from sensorbot.registry.declare import declared


@DEVICE.register("aesop")
@declared
class AesopRobot(LinkParameters):
    """Driver of the AESOP-style robot: joint feedback, limited moves, stop, e-stop, status.

    Its parameters are the link parameters (``url``, ``timeout_s``, ``retries``, ...) it inherits from
    :class:`~sensorbot.devices.link.LinkParameters`; ``connect()`` reads the controller's model, joint
    count, joint limits and velocity limits.
    """

    link: SerialLink | None = field(init=False, default=None, repr=False)
    model: str = field(init=False, default="", repr=False)
    n_joints: int = field(init=False, default=0, repr=False)
    limits: np.ndarray = field(init=False, default_factory=lambda: np.empty((0, 2)), repr=False)
    velocity_limits: np.ndarray = field(init=False, default_factory=lambda: np.empty(0), repr=False)

    def connect(self) -> None:
        self.link = open_link(self.settings)
        model, n = self.command("INFO?").split()
        self.model, self.n_joints = model, int(n)
        self.limits = np.array(self.command("LIMITS?").split(), dtype=float).reshape(self.n_joints, 2)
        self.velocity_limits = np.array(self.command("VLIM?").split(), dtype=float)

    def command(self, text: str) -> str:
        """One checked command; damaged or lost replies are retried, a lost port reopened once.

        Only idempotent commands are retried blindly; a MOVE is idempotent too (same target). The
        controller keeps no per-connection state, so a reopened port needs nothing restored.
        """
        assert self.link is not None, "call connect() first"
        link = self.link

        def once() -> str:
            link.write(encode_line(text))
            return decode_reply(link.read_until(b"\r"))

        return with_retries(link, once, text, self.retries)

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
        self.command("MOVE " + encode_joints(q))
        if wait:
            self.wait_until_idle(timeout_s)

    def wait_until_idle(self, timeout_s: float = 60.0, poll_s: float = 0.005) -> None:
        deadline = time.monotonic() + timeout_s
        while (state := self.status()) == "MOVING":
            if time.monotonic() > deadline:
                raise DeviceTimeout(f"robot still moving after {timeout_s} s")
            time.sleep(poll_s)
        if state == "ESTOP":
            raise DeviceRefused(ERR_ESTOP, "emergency stop engaged")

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
