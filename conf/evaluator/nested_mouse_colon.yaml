# Nested cross-validation on the mouse colon data: leave one mouse out outside; inside every outer fold the
# search space below is tuned on 5 grouped folds of that fold's training mice (no mouse on both sides), and
# the best candidate (inner balanced accuracy) predicts the held-out mouse. See src/.../evaluation/nested.py.
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/nested@_here_
  - _self_

name: nested
outer:
  name: leave_one_group_out
  key: mouse
inner:
  name: group_kfold
  key: mouse
  n_splits: 5
  seed: 0
space:
  # The steps of conf/experiment/raman_nested_mouse_colon.yaml: 0 derivative, 1 baseline, 2 normalisation.
  preprocess.steps.0.deriv: [0, 1]
  preprocess.steps.1.name: [passthrough, asls]
  preprocess.steps.2.name: [normalize_minmax, snv]
  classifier:
    - {name: lda, solver: svd}
    - {name: logistic, C: 1.0, max_iter: 1000}
    - {name: svm, kernel: rbf, C: 10.0, gamma: scale, probability: false, random_state: 0}
