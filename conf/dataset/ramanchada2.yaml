# ramanchada2 reference materials (CHARISMA, MIT): 146 raw spectra on 6 instruments (B&W Tek and Horiba exports)
# with metadata.csv. Instruments' axes differ, so `resample` puts them on one axis (cm^-1); spectra that do not
# cover it are refused (listed in the log). load_spectra() gives the raw spectra.
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/ramanchada2@_here_
  - _self_

name: ramanchada2
resample:
  start: 150      # cm^-1
  stop: 1990      # cm^-1 (one instrument stops at 2000)
  step: 2         # cm^-1
  mode: interpolate
  coverage: refuse
