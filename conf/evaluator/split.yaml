# One fold by metadata: train on spectra whose `key` is in `train`, test on those in `test`.
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/split@_here_
  - _self_

name: split
key: water
train: [FW, ref]
test: [SW]
