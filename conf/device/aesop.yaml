# AESOP 1000-style positioning robot (seed §4.4.2). Its controller's protocol is not public; the driver
# speaks sensorbot's checked line protocol (src/sensorbot/devices/line_protocol.py).
# The parameters not set here keep their declared defaults (sensorbot-list device); device.<key>=... sets any.
defaults:
  - /declared/device/aesop@_here_
  - _self_

name: aesop
