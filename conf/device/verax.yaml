# VERAX-style Raman spectrometer (seed §4.4.4: 785 nm, fibre probe). Its real protocol is not public;
# the driver speaks sensorbot's checked line protocol (src/sensorbot/devices/line_protocol.py).
# The parameters not set here keep their declared defaults (sensorbot-list device); device.<key>=... sets any.
defaults:
  - /declared/device/verax@_here_
  - _self_

name: verax
