# @package _global_
# Seed §5.3.4.1, Tables 5.1-5.3: point-contact calibration reaches zero closed-loop error but wrong
# open-loop positions (d1, theta1 and the loop row's d0, a0 are unidentifiable).
defaults:
  - /robot: point_contact_robot
  - /calibration: point_contact_bh
  - /declared/experiment/point_contact_demo@task
  - _self_
task:
  name: point_contact_demo
  loop_closing: {alpha: 3.6, a: 737.0, theta: 0.0, d: 1594.0}   # true loop row, Table 5.1 joint 0 (mm, rad)
