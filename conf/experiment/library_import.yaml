# @package _global_
# Store a dataset in the spectral library (default SQLite runs/library.db):
#   sensorbot experiment=library_import                                    # embedded RaMPP spectra
#   sensorbot experiment=library_import dataset=ramanchada2 task.note=charisma
#   sensorbot experiment=library_import dataset=text_folder 'dataset.paths=[/data/lab]' task.url=postgresql+psycopg://u@h/db
defaults:
  - /dataset: rampp
  - _self_

task:
  name: library_import
  url: runs/library.db
  on_duplicate: skip     # skip | error (content-hash duplicates)
  note: null             # stored as metadata import_note
  raw_axes: true         # keep each file's own axis (datasets that read files)
