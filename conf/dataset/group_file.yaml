# Spectra of the groups stored in a group file (written by experiment=groups_setops); labels = group names.
name: group_file
path: runs/groups.yaml   # relative to the repository root, or absolute
groups: null             # names to load; null = all
reader: auto
resample: null           # {step, mode, coverage} (+ start, stop unless the groups share one range), cm^-1
