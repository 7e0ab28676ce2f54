"""An example sensorbot lab package (configs in ``conf/``, one preprocessing step in ``steps.py``)."""
