# @package _global_
# Cross-validated classification with any evaluator (leave_one_out, leave_one_group_out, split,
# stratified_kfold). Default: RaMPP, train fresh water + references, test sea water.
#   sensorbot -m experiment=raman_evaluate classifier=lda,svm,mlp
# The real-data tasks have their own experiment files (same experiment, other defaults):
#   raman_evaluate_rampp, raman_evaluate_ramanchada2, raman_evaluate_mouse_colon
defaults:
  - /dataset: rampp
  - /preprocess: none
  - /feature: pca
  - /classifier: lda
  - /evaluator: rampp_water
  - /declared/experiment/raman_evaluate@task
  - _self_

task:
  name: raman_evaluate
