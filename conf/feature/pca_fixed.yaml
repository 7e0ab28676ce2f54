# PCA with a fixed number of components instead of a variance threshold.
defaults:
  - /declared/feature/pca@_here_
  - _self_

name: pca
n_components: 10
