# @package _global_
# Which background method is better (seed §3.5.3.1)? Synthetic spectra with known backgrounds (FS ratios
# 0.1..1000 as in Cao et al. 2007) and real fluorescent spectra (ramanchada2 raw files), scored by background
# RMSE, peak-area error and (real data) negative area. Needs pybaselines for the peer methods (test extra).
defaults:
  - /dataset: ramanchada2
  - _self_

task:
  name: background_benchmark
  methods: [adaptive_minmax, adaptive_minmax_weighted, morphological_2d, rolling_circle, imodpoly,
            pybaselines_imodpoly, pybaselines_asls, pybaselines_adaptive_minmax]
  fs_ratios: [0.1, 1.0, 10.0, 100.0, 1000.0]
  spectra_per_ratio: 20
  n_points: 1000
  start: 400.0         # cm^-1
  stop: 1800.0         # cm^-1
  noise: 1.0           # x shot noise of ~1000 Raman counts
  spikes: 3            # cosmic rays per spectrum
  median_window: 5     # points; applied before every method
  real_data: true
  max_real: 60         # real spectra scored (evenly sampled from the dataset)
