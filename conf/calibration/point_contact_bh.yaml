# Bennett & Hollerbach point-contact calibration as rerun in seed Table 5.1: a loop-closing DH row
# (row 0, mm and rad) and Levenberg-Marquardt on the closed-loop tip positions (target 0).
# The parameters not set here keep their declared defaults (sensorbot-list calibration); calibration.<key>=... sets any.
defaults:
  - /declared/calibration/point_contact_bh@_here_
  - _self_

name: point_contact_bh
loop_closing: {alpha: 3.6, a: 737.0, theta: 0.0, d: 1594.0}   # initial loop row
excluded: [joint0.alpha, joint0.theta, joint2.d, joint6.alpha]  # the asterisks of Table 5.1
