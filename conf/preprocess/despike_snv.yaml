# Cosmic-ray removal, imodpoly background (Zhao et al. 2007, order 5) and standard normal variate.
steps:
  - name: spike_removal
    threshold: 6.0       # modified z-score of the first difference
    window: 3            # points each side used to fill a spike
  - name: imodpoly
    order: 5
  - name: snv
