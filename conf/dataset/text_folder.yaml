# Spectra from files and folders (two-column text, B&W Tek, Horiba, wide tables, SPC: `reader: auto` picks by
# extension and content). Groups (labels) come from subfolder names below each folder: here the instrument
# folders of the ramanchada2 data (FMNT-M_BW532, ..., FNMT-B_BW785/twinning).
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/files@_here_
  - _self_

name: files
paths: [../shared/data/ramanchada2/ramanchada2/auxiliary/spectra/datasets2]  # files or folders (repo-relative or absolute)
pattern: "*.txt"       # glob inside the folders
resample:              # null = all files must share one axis
  start: 150           # cm^-1
  stop: 1990           # cm^-1
  step: 2              # cm^-1
  mode: interpolate    # bin | interpolate
  coverage: refuse     # refuse | crop
