# NDI Polaris optical tracker (seed §4.4.7). url: a serial port (/dev/ttyUSB0), socket://host:port,
# or an emulator's pty; empty means "start the emulator" where an experiment supports it.
# The parameters not set here keep their declared defaults (sensorbot-list device); device.<key>=... sets any.
defaults:
  - /declared/device/polaris@_here_
  - _self_

name: polaris
