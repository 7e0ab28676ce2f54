# RaMPP microplastics library (RaMPP, Maki-science, CC BY 4.0): 129 spectra x 1600 points, 11 polymers.
# path: null = the copy embedded in the package (src/sensorbot/data/rampp); or a folder with the three CSVs,
# absolute or relative to the repository root, e.g. ../shared/data/rampp
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/rampp@_here_
  - _self_

name: rampp
