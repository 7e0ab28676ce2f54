# @package _global_
# Peak characterization (seed §3.5.4.2, Fig. 3.6) of every group mean, with the band table's assignments.
#   sensorbot experiment=raman_peaks dataset=ramanchada2 preprocess=default 'dataset.materials=[polystyrene]'
#   sensorbot experiment=raman_peaks peaks.method=both      (Nelder-Mead and least squares side by side)
defaults:
  - /dataset: rampp
  - /preprocess: none
  - /analysis@peaks: peak_characterization
  - /analysis@bands: band_lookup
  - /plot: interpretation
  - /declared/experiment/raman_peaks@task
  - _self_

task:
  name: raman_peaks

plot:
  discriminating_regions: null   # needs two groups: see raman_discriminate

bands:
  categories: [polymer]   # the default data are RaMPP polymers: no tissue or carotenoid assignments
                          # (other data: bands.categories=null for all, or the categories that fit)
