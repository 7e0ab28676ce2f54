# @package _global_
# Train preprocessing + features + classifier on chosen spectra and log one loadable MLflow model (pyfunc:
# raw spectra with their axis in, class + confidence out). Apply it with experiment=raman_classify.
defaults:
  - /dataset: rampp
  - /preprocess: none
  - /feature: pca
  - /classifier: lda
  - /declared/experiment/raman_train@task
  - _self_

task:
  name: raman_train
  train:              # metadata filter of the training spectra (null = all selected spectra)
    water: [FW, ref]
  test:               # optional held-out spectra, classified with the trained model
    water: [SW]
