# k-nearest neighbours, Euclidean distance in feature space (seed §2.2.3.1).
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/knn@_here_
  - _self_

name: knn
