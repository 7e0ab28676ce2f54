# Thermo Galactic SPC files: every sub-file becomes a spectrum (metadata: z, w, units, comment, log block).
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/files@_here_
  - _self_

name: files
paths: [../shared/data/spc/RAMAN.SPC]   # SPC files or folders, relative to the repository root or absolute
pattern: "*.[sS][pP][cC]"
recursive: false
reader: spc
