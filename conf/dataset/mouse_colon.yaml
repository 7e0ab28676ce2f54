# Mouse colon tissue (GPL-3.0): 753 mean spectra x 696 points (400-1790 cm^-1, step 2), already despiked,
# wavenumber-calibrated and baseline-corrected. Labels: Normal / Adenom / Karzinom / Hp; metadata mouse (144 mice).
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/mouse_colon@_here_
  - _self_

name: mouse_colon
