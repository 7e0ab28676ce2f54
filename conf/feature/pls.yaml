# PLS X scores (supervised; refit on every evaluation fold).
# The parameters not set here keep their declared defaults (sensorbot-list feature); feature.<key>=... sets any.
defaults:
  - /declared/feature/pls@_here_
  - _self_

name: pls
