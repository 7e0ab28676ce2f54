# The seed's technique, faithfully (§5.4.4): metres/radians internally, perturbation identification
# (deep then regular), bounded Nelder-Mead on the mean deviation repeated while it improves > 1 %.
# The parameters not set here keep their declared defaults (sensorbot-list calibration); calibration.<key>=... sets any.
defaults:
  - /declared/calibration/fixed_point_nm@_here_
  - _self_

name: fixed_point_nm
