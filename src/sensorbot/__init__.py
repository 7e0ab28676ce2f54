"""sensorbot: declarative experiments for sensor-integrated robotic systems."""

__version__ = "0.1.0"
