"""AESOP 1000-style positioning robot (seed §4.4.2, §5.6.2.1): its commands, codes and joint values.

The seed's AESOP ran a custom control system whose protocol is not public, so driver and emulator
speak :mod:`sensorbot.devices.line_protocol` (checked text lines).

Commands: ``INFO?`` (model, number of joints), ``LIMITS?`` (lower/upper per joint), ``VLIM?``
(velocity limits, rad/s or mm/s), ``J?`` (device time in ms, then the joint values), ``STATUS?``
(``IDLE``, ``MOVING`` or ``ESTOP``), ``MOVE <q1> … <qn>``, ``STOP``, ``ESTOP``, ``RESET``.
Errors: 1 unknown command, 2 joint beyond its limits, 3 bad arguments, 5 emergency stop engaged.
"""

from __future__ import annotations

from collections.abc import Iterable

ERR_UNKNOWN_COMMAND, ERR_BEYOND_LIMITS, ERR_BAD_ARGUMENTS, ERR_ESTOP = 1, 2, 3, 5
"""The ``ERR <code>`` codes of the commands."""


def encode_joints(values: Iterable[float]) -> str:
    """Joint values (rad or mm) as ``J?`` answers and ``MOVE`` takes them: space-separated, 9 decimals."""
    return " ".join(f"{v:.9f}" for v in values)
