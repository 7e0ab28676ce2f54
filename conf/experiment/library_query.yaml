# @package _global_
# Query the spectral library by metadata and export the matches (wide TSV with a metadata header block):
#   sensorbot experiment=library_query 'dataset.where={water: SW, label: [PS, PE]}'
#   sensorbot experiment=library_query 'dataset.where={material: silicon, laser_wl: 785}' dataset.resample='{start: 200, stop: 1800, step: 2}'
# Any other experiment takes the same query as its input with dataset=library_query.
defaults:
  - /dataset: library_query
  - /declared/experiment/library_query@task
  - _self_

task:
  name: library_query
