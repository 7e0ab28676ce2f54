# @package _global_
# First vertical slice (seed §3.5.4): RaMPP microplastics, PCA + classifier, trained on fresh water and
# reference spectra, tested on sea-water spectra. Swap the classifier with classifier=knn.
defaults:
  - /dataset: rampp
  - /feature: pca
  - /classifier: lda
  - /declared/experiment/raman_baseline@task
  - _self_

task:
  name: raman_baseline
  train:
    water: [FW, ref]
  test:
    water: [SW]
