# PCA scores: the fewest components explaining at least this fraction of variance (seed §3.5.4: 0.95).
# Set n_components to fix the number instead.
# The parameters not set here keep their declared defaults (sensorbot-list feature); feature.<key>=... sets any.
defaults:
  - /declared/feature/pca@_here_
  - _self_

name: pca
