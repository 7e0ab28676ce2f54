# @package _global_
# Preprocess a dataset and log the processed spectra, failures and a raw-vs-background figure (seed §3.5.3).
# Swap the pipeline with preprocess=<file in conf/preprocess> and the data with dataset=<file in conf/dataset>,
# e.g. `sensorbot experiment=preprocess_only dataset=ramanchada2 preprocess=default`.
defaults:
  - /dataset: ramanchada2
  - /preprocess: default
  - /declared/experiment/preprocess_only@task
  - _self_

task:
  name: preprocess_only
