# Spectra from the spectral library (SQLite by default; any SQLAlchemy URL, e.g. postgresql+psycopg://u@host/db).
# where: {key: value | [values] | {op: value}} with op in ==, !=, <, <=, >, >=, in, not in, like; all conditions
# must hold. label, source and name are columns; every other key is a metadata field.
# The parameters not set here keep their declared defaults (sensorbot-list dataset); dataset.<key>=... sets any.
defaults:
  - /declared/dataset/library_query@_here_
  - _self_

name: library_query
url: runs/library.db     # relative to the repository root, or absolute, or a URL
