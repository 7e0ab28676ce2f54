# Peak characterization (seed §3.5.4.2): sliding-window candidates, regions walked down both sides and clipped
# to the narrower one, Gaussian-Lorentzian sum (Eq. 3.1) fitted per peak; R^2 per peak.
# The parameters not set here keep their declared defaults (sensorbot-list analysis); analysis.<key>=... sets any.
defaults:
  - /declared/analysis/peak_characterization@_here_
  - _self_

name: peak_characterization
