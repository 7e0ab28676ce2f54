# @package _global_
# Classify spectra of any dataset with a model logged by raman_train:
#   sensorbot experiment=raman_classify task.model=<run id | runs:/<id>/model | path> dataset=...
defaults:
  - /dataset: rampp
  - /declared/experiment/raman_classify@task
  - _self_

task:
  name: raman_classify
  model: ???          # required: run id, MLflow model URI, or local path
