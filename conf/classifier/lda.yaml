# Linear discriminant analysis (seed §3.5.4.1) on the feature scores.
name: lda
solver: svd
