# Thermo Galactic SPC files: every sub-file becomes a spectrum (metadata: z, w, units, comment, log block).
name: files
paths: [../shared/data/spc/RAMAN.SPC]   # SPC files or folders, relative to the repository root or absolute
pattern: "*.[sS][pP][cC]"
recursive: false
reader: spc
groups: subfolder
resample: null         # {start, stop, step, mode, coverage} in cm^-1 when files have different axes
