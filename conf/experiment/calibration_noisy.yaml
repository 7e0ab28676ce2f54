# @package _global_
# Seed §5.6.4: noisy simulation of fixed-point calibration + registration.
# robot=aesop1000|microscribe_g2x|puma560|stanford_arm picks the true model; the initial model is
# conf/robot/<robot>_perturbed.yaml (seed Tables 5.6-5.15). calibration=fixed_point_nm|fixed_point_lm,
# registration=similarity_nm|umeyama.
defaults:
  - /robot: aesop1000
  - /robot@initial_robot: ${robot}_perturbed
  - /calibration: fixed_point_lm
  - /registration: similarity_nm
  - /declared/experiment/calibration_noisy@task
  - _self_
task:
  name: calibration_noisy
  # The protocol is seed Table 5.5's for the robot; change it with e.g. task.fixed_points=3
  # task.configurations_per_point=25, or give the points with task.fixed_points_mm=[[x, y, z], ...].
  # Every other task parameter keeps its declared default: sensorbot-list experiment shows them.
