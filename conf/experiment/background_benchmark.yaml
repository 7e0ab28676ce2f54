# @package _global_
# Which background method is better (seed §3.5.3.1)? Synthetic spectra with known backgrounds (FS ratios
# 0.1..1000 as in Cao et al. 2007) and real fluorescent spectra (ramanchada2 raw files), scored by background
# RMSE, peak-area error and (real data) negative area. Needs pybaselines for the peer methods (test extra).
defaults:
  - /dataset: ramanchada2
  - /declared/experiment/background_benchmark@task
  - _self_

task:
  name: background_benchmark
