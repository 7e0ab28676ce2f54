# PCA with a fixed number of components instead of a variance threshold.
name: pca
n_components: 10
