# @package _global_
# Store a dataset in the spectral library (default SQLite runs/library.db):
#   sensorbot experiment=library_import                                    # embedded RaMPP spectra
#   sensorbot experiment=library_import dataset=ramanchada2 task.note=charisma
#   sensorbot experiment=library_import dataset=text_folder 'dataset.paths=[/data/lab]' task.url=postgresql+psycopg://u@h/db
defaults:
  - /dataset: rampp
  - /declared/experiment/library_import@task
  - _self_

task:
  name: library_import
  url: runs/library.db
