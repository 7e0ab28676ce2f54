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
  # The steps of conf/experiment/raman_nested_mouse_colon.yaml: 0 Savitzky-Golay (smoothing or first
  # derivative), 1 baseline, 2 normalisation; the classifiers see the intensities (no PCA). Class-weighted
  # logistic regression: the metric is balanced accuracy and 40 % of the spectra are abnormal.
  preprocess.steps.0.deriv: [0, 1]
  preprocess.steps.1.name: [passthrough, asls]
  preprocess.steps.2.name: [normalize_minmax, snv]
  classifier:
    - {name: logistic, C: 0.03, class_weight: balanced}
    - {name: logistic, C: 0.1, class_weight: balanced}
    - {name: plsda, n_components: 10}
