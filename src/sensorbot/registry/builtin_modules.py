"""Packages whose import registers the built-in components (each imports its component modules)."""

MODULES: tuple[str, ...] = (
    "sensorbot.spectra",
    "sensorbot.kinematics",
    "sensorbot.calibration",
    "sensorbot.guidance",
    "sensorbot.devices",
    "sensorbot.experiments",
)
