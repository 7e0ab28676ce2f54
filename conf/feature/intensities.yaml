# The preprocessed intensities themselves, no dimensionality reduction (seed §3.5.4).
defaults:
  - /declared/feature/intensities@_here_
  - _self_

name: intensities
