# @package _global_
# Mouse colon, normal vs abnormal (adenoma + carcinoma), nested leave-one-mouse-out over derivative order,
# baseline, normalisation and classifier (conf/evaluator/nested_mouse_colon.yaml). Logs the outer accuracy,
# the choice per held-out mouse (nested/chosen_per_fold.tsv), its spread, and the best non-nested figure of
# the same search (metric non_nested.best_balanced_accuracy; `optimism` is the difference).
#   sensorbot experiment=raman_nested_mouse_colon
defaults:
  - raman_evaluate
  - override /dataset: mouse_colon
  - override /evaluator: nested_mouse_colon
  - override /feature: intensities
  - override /classifier: logistic    # the space's classifiers replace it in every candidate
  - _self_

dataset:
  classes: [Normal, Adenom, Karzinom]
preprocess:
  steps:
    - name: savgol          # Savitzky-Golay smoothing (deriv 0) or first derivative (deriv 1)
      window: 21            # points (42 cm^-1); 7, 11 and 15 scored lower, leave one mouse out, not nested
      deriv: 0
    - name: passthrough     # or a baseline: asls (the spectra are already baseline-corrected)
    - name: normalize_minmax
classifier:
  C: 0.1
  class_weight: balanced
task:
  relabel:
    Normal: normal
    Adenom: abnormal
    Karzinom: abnormal
