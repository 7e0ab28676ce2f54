# @package _global_
# The seed's figures (§3.5.5) for any dataset and preprocessing, as PNG (MLflow) and SVG in figures/.
#   sensorbot experiment=raman_plots dataset=rampp
#   sensorbot experiment=raman_plots dataset=ramanchada2 preprocess=default plot=interpretation
# The evaluation behind the confusion matrix and pie charts uses evaluator/feature/classifier below.
defaults:
  - /dataset: rampp
  - /preprocess: none
  - /feature: pca
  - /classifier: lda
  - /evaluator: stratified_kfold
  - /analysis@peaks: peak_characterization
  - /analysis@discriminate: discriminating_regions
  - /analysis@bands: band_lookup
  - /plot: standard
  - /declared/experiment/raman_plots@task
  - _self_

task:
  name: raman_plots

peaks:
  min_height_fraction: 0.05   # plots: only the clearer peaks (the seed's 1 % also labels noise)

bands:
  categories: [polymer]   # the default data are RaMPP polymers: no tissue or carotenoid assignments
                          # (other data: bands.categories=null for all, or the categories that fit)
