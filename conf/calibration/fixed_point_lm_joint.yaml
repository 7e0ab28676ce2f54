# Beyond the seed's protocol: fixed_point_lm, then the model and the registration solved together with
# the registration readings (joint values at the fiducials + fiducial coordinates) as data. The
# experiment's registration component is then not used. Every fixed_point_lm key applies.
# The parameters not set here keep their declared defaults (sensorbot-list calibration); calibration.<key>=... sets any.
defaults:
  - /declared/calibration/fixed_point_lm_joint@_here_
  - _self_

name: fixed_point_lm_joint
