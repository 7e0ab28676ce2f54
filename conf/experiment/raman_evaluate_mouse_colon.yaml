# @package _global_
# Mouse colon tissue: normal vs abnormal (adenoma + carcinoma; Hp excluded), leave one mouse out. The spectra
# are already despiked and baseline-corrected; each is min-max normalised. 4-class: add '~task.relabel'.
#   sensorbot -m experiment=raman_evaluate_mouse_colon classifier=lda,svm,mlp
defaults:
  - raman_evaluate
  - override /dataset: mouse_colon
  - override /evaluator: leave_one_mouse_out
  - _self_

dataset:
  classes: [Normal, Adenom, Karzinom]
preprocess:
  steps:
    - name: normalize_minmax
task:
  relabel:
    Normal: normal
    Adenom: abnormal
    Karzinom: abnormal
