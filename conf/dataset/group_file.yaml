# Spectra of the groups stored in a group file (written by experiment=groups_setops); labels = group names.
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/group_file@_here_
  - _self_

name: group_file
path: runs/groups.yaml   # relative to the repository root, or absolute
