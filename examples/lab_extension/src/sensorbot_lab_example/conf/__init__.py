"""The lab's config folder (declared through the ``sensorbot.conf`` entry point)."""
