# Band assignment lookup: components with a Raman band near a peak. The shipped table
# (src/sensorbot/data/bands/raman_bands.csv) cites a literature source per band; replace it with `path` or add
# a lab's own bands with `extra_paths` (same CSV columns: position_cm, tolerance_cm, component, category,
# assignment, reference). Paths are absolute or relative to the repository root.
# The parameters not set here keep their declared defaults (sensorbot-list analysis); analysis.<key>=... sets any.
defaults:
  - /declared/analysis/band_lookup@_here_
  - _self_

name: band_lookup
extra_paths: []
