# Linear discriminant analysis (seed §3.5.4.1) on the feature scores.
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/lda@_here_
  - _self_

name: lda
