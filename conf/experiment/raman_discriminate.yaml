# @package _global_
# Discriminating-region analysis (seed §3.5.4.3, Fig. 3.7) on the mouse colon data: normal vs abnormal
# (adenoma + carcinoma; Hp left out). PLS coefficients -> regions; peaks of both means inside them -> band table.
#   sensorbot experiment=raman_discriminate dataset=mouse_colon
# Other data: set discriminate.groups, e.g. dataset=rampp 'discriminate.groups={PS: [PS], ABS: [ABS]}'.
defaults:
  - /dataset: mouse_colon
  - /preprocess: none
  - /analysis@discriminate: discriminating_regions
  - /analysis@peaks: peak_characterization
  - /analysis@bands: band_lookup
  - /plot: discriminate
  - _self_

preprocess:
  steps:
    - name: normalize_minmax   # the spectra are already despiked and baseline-corrected

discriminate:
  groups:
    normal: [Normal]
    abnormal: [Adenom, Karzinom]

peaks:
  min_height_fraction: 0.02

bands:
  categories: [protein, lipid, nucleic_acid, carbohydrate, carotenoid, mineral]   # tissue: no polymers

task:
  name: raman_discriminate
  select: {}
  exclude: {}
  label_key: null
  relabel: {}
  resample: null
  colors: null
  region_tolerance_cm: 2.0   # a peak centre this close to a region (cm^-1) counts as inside it
