# Closed-form least-squares similarity (Umeyama 1991): rotation, translation and scale.
defaults:
  - /declared/registration/umeyama@_here_
  - _self_

name: umeyama
