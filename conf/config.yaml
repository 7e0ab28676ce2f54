# sensorbot's primary config. Pick an experiment with experiment=<name>; every run is tracked in MLflow.
defaults:
  - tracking: default
  - experiment: raman_baseline
  - _self_

# Seeds Python, numpy and torch for the run; `sensorbot -m seed=1,2,3` repeats an experiment.
seed: 0

hydra:
  run:
    dir: runs/hydra/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    mlflow_sweep:
      _target_: sensorbot.tracking.sweep.MlflowSweepCallback
