# @package _global_
# Seed 5.4 on a lab's own data: fixed-point CSV + registration CSV -> calibrated robot registered to the
# target frame, logged as calibrated_registered_robot.yaml (use it with robot=file robot.path=...).
# robot = the initial (nominal) model of the recorded arm. Formats: sensorbot.calibration.joint_data
# (point,q1..qN / fiducial,q1..qN,x_mm,y_mm,z_mm; rad, mm). Empty paths = the packaged synthetic
# MicroScribe examples in src/sensorbot/data/calibration/. calibration=fixed_point_lm_joint makes the
# registration readings part of the calibration.
defaults:
  - /robot: microscribe_g2x
  - /calibration: fixed_point_lm
  - /registration: similarity_nm
  - /declared/experiment/calibration_real@task
  - _self_
task:
  name: calibration_real
