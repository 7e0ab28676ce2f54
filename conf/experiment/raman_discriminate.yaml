# @package _global_
# Discriminating-region analysis (seed §3.5.4.3, Fig. 3.7), by default on the mouse colon data: normal vs abnormal
# (adenoma + carcinoma merged by task.relabel; Hp left out by task.exclude). PLS coefficients -> regions; peaks of
# both group means inside them -> band table (biological categories only).
#   sensorbot experiment=raman_discriminate dataset=mouse_colon
# Other data: name the two groups, e.g. dataset=rampp 'discriminate.groups={PS: [PS], ABS: [ABS]}' bands.categories=null
# (with discriminate.groups null the data must have exactly two labels; they are compared in sorted order).
defaults:
  - /dataset: mouse_colon
  - /preprocess: none
  - /analysis@discriminate: discriminating_regions
  - /analysis@peaks: peak_characterization
  - /analysis@bands: band_lookup
  - /plot: discriminate
  - /declared/experiment/raman_discriminate@task
  - _self_

preprocess:
  steps:
    - name: normalize_minmax   # the mouse colon spectra are already despiked and baseline-corrected

peaks:
  min_height_fraction: 0.02

bands:
  categories: [protein, lipid, nucleic_acid, carbohydrate, carotenoid, mineral]   # tissue: no polymers

task:
  name: raman_discriminate
  exclude:
    label: [Hp]               # mouse colon: hyperplastic polyps are neither normal nor neoplastic
  relabel:                    # labels not listed keep their name
    Normal: normal
    Adenom: abnormal
    Karzinom: abnormal
  region_tolerance_cm: 2.0   # a peak centre this close to a region (cm^-1) counts as inside it
