# Stratified k-fold (class proportions kept per fold), shuffled with `seed`.
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/stratified_kfold@_here_
  - _self_

name: stratified_kfold
