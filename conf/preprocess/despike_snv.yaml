# Cosmic-ray removal, imodpoly background (Zhao et al. 2007, order 5) and standard normal variate.
steps:
  - name: spike_removal     # modified z-score 6 of the first difference, 3 points each side (its defaults)
  - name: imodpoly
    order: 5
  - name: snv
