# @package _global_
# Leave-one-out evaluation (seed §3.5.4, §3.6): PCA (95 % variance) recomputed and the classifier retrained
# for every spectrum left out. Default data: the embedded RaMPP library (already processed, so no
# preprocessing). Compare classifiers side by side: sensorbot -m experiment=raman_loo classifier=lda,svm,mlp
defaults:
  - /dataset: rampp
  - /preprocess: none
  - /feature: pca
  - /classifier: lda
  - /declared/experiment/raman_loo@task
  - _self_

task:
  name: raman_loo
