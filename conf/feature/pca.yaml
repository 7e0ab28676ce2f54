# PCA scores: the fewest components explaining at least this fraction of variance (seed §3.5.4: 0.95).
# Set n_components to fix the number instead.
name: pca
variance: 0.95
n_components: null
