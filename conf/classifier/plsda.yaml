# PLS-DA: PLS regression onto one-hot class indicators, class = largest predicted indicator.
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/plsda@_here_
  - _self_

name: plsda
