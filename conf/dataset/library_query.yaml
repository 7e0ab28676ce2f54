# Spectra from the spectral library (SQLite by default; any SQLAlchemy URL, e.g. postgresql+psycopg://u@host/db).
# where: {key: value | [values] | {op: value}} with op in ==, !=, <, <=, >, >=, in, not in, like; all conditions
# must hold. label, source and name are columns; every other key is a metadata field.
name: library_query
url: runs/library.db     # relative to the repository root, or absolute, or a URL
where: null             # null = every spectrum; e.g. 'dataset.where={water: SW, label: [PS, PE]}' on the CLI
label_by: label          # metadata field used as the label
resample: null           # {start, stop, step, mode, coverage} (cm^-1) when the matches have different axes
limit: null
