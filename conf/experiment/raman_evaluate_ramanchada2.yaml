# @package _global_
# ramanchada2 reference materials: polystyrene / calcite / silicon, leave one instrument out, on the common
# range 150-1990 cm^-1 (the dataset resamples), raw counts -> seed preprocessing chain.
#   sensorbot -m experiment=raman_evaluate_ramanchada2 classifier=lda,svm,mlp
defaults:
  - raman_evaluate
  - override /dataset: ramanchada2
  - override /preprocess: default
  - override /evaluator: leave_one_instrument_out
  - _self_

dataset:
  materials: [polystyrene, calcite, silicon]
