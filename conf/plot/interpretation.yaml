# Interpretation figures only: fitted peaks (Fig. 3.6), discriminating regions (Fig. 3.7), peak lookup.
fitted_peaks:
  name: fitted_peaks
  group: null
peak_lookup:
  name: peak_lookup
  group: null
  positions: null
  max_labels: 12
discriminating_regions:
  name: discriminating_regions
  max_labels: 12
