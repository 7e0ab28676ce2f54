# @package _global_
# Optuna search (hydra-optuna-sweeper) over the raman_baseline slice with an SVM: PCA variance, C, gamma.
# Run with -m; each trial is a child run of one MLflow parent, which gets the best parameters.
#   sensorbot -m experiment=tune_raman_svm hydra.sweeper.n_trials=20
defaults:
  - raman_baseline
  - override /classifier: svm
  - override /hydra/sweeper: optuna
  - _self_

objective: balanced_accuracy

hydra:
  sweeper:
    direction: maximize
    study_name: tune_raman_svm
    n_trials: 12
    n_jobs: 1
    sampler:
      seed: ${seed}
    params:
      feature.variance: interval(0.90, 0.999)
      classifier.C: tag(log, interval(0.1, 1000))
      classifier.gamma: choice(scale, auto)
