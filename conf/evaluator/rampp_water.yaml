# RaMPP: train on fresh-water and reference spectra, test on sea-water spectra (11 polymers).
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/split@_here_
  - _self_

name: split
key: water
train: [FW, ref]
test: [SW]
