# Nested evaluation of the RaMPP water task: the outer fold is the fixed split (train fresh water + references,
# test sea water); the number of PCA components and the classifier are chosen on 3 stratified folds of the
# training spectra only, then scored on sea water.
#   sensorbot experiment=raman_evaluate_rampp evaluator=nested_rampp
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/nested@_here_
  - _self_

name: nested
outer:
  name: split
  key: water
  train: [FW, ref]
  test: [SW]
inner:
  name: stratified_kfold
  n_splits: 3
  seed: 0
space:
  feature.n_components: [10, 25]
  classifier:
    - {name: lda, solver: svd}
    - {name: svm, kernel: rbf, C: 10.0, gamma: scale, probability: false, random_state: 0}
