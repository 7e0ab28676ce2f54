# Stratified k-fold (class proportions kept per fold), shuffled with `seed`.
name: stratified_kfold
n_splits: 5
shuffle: true
seed: 0
missing_class: error
