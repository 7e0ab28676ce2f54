# The seed's future work (§5.10): the fixed-point deviations solved by bounded least squares (scipy
# trust-region reflective) with identifiability from a pivoted QR / SVD of the identification Jacobian.
# The parameters not set here keep their declared defaults (sensorbot-list calibration); calibration.<key>=... sets any.
defaults:
  - /declared/calibration/fixed_point_lm@_here_
  - _self_

name: fixed_point_lm
