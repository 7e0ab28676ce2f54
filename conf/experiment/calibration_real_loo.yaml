# @package _global_
# Seed §5.6.5: leave-one-fixed-point-out calibration of recorded joint configurations (Tables 5.30/5.31).
# robot = the initial model of the recorded arm. task.data_path: a CSV in the format of
# sensorbot.calibration.joint_data (point,q1..qN; rad / mm); empty = the packaged synthetic
# MicroScribe example src/sensorbot/data/calibration/microscribe_g2x_fixed_points.csv.
defaults:
  - /robot: microscribe_g2x
  - /calibration: fixed_point_lm
  - /declared/experiment/calibration_real_loo@task
  - _self_
task:
  name: calibration_real_loo
