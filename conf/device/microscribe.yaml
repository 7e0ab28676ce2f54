# MicroScribe G2X-style 5-joint tracking arm (seed §4.4.1). url as for polaris.
# The parameters not set here keep their declared defaults (sensorbot-list device); device.<key>=... sets any.
defaults:
  - /declared/device/microscribe@_here_
  - _self_

name: microscribe
