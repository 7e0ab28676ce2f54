# @package _global_
# RaMPP microplastics (11 polymers): train fresh water + references, test sea water.
#   sensorbot -m experiment=raman_evaluate_rampp classifier=lda,svm,mlp
defaults:
  - raman_evaluate
  - override /dataset: rampp
  - override /evaluator: rampp_water
  # RaMPP spectra are already processed (scaled 0..1): the biofilm's polyene bands are excluded, then SNV.
  - override /preprocess: polyene_excluded
  - _self_

task:
  resample:           # the spectra share one axis; crop the unused ends (cm^-1)
    start: 200.0
    stop: 3400.0
    step: 2.0
    mode: interpolate
