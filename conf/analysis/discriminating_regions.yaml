# Discriminating regions (seed §3.5.4.3): PLS regression of a 0/1 group response on the intensities; the
# wavenumbers whose coefficients reach the threshold are the regions that tell the two groups apart.
# The parameters not set here keep their declared defaults (sensorbot-list analysis); analysis.<key>=... sets any.
defaults:
  - /declared/analysis/discriminating_regions@_here_
  - _self_

name: discriminating_regions
