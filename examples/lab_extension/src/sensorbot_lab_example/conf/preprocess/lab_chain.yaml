# The lab's chain: built-in median filter, the lab's own percentile offset step, then 0..1 min-max normalisation.
steps:
  - name: median_filter
    window: 3
  - name: lab_subtract_percentile
    percentile: 2.0
  - name: normalize_minmax
