# k-nearest neighbours, Euclidean distance in feature space (seed §2.2.3.1).
name: knn
n_neighbors: 1
