# Band assignment lookup: components with a Raman band near a peak. The shipped table
# (src/sensorbot/data/bands/raman_bands.csv) cites a literature source per band; replace it with `path` or add
# a lab's own bands with `extra_paths` (same CSV columns: position_cm, tolerance_cm, component, category,
# assignment, reference). Paths are absolute or relative to the repository root.
name: band_lookup
path: null           # null = the shipped table
extra_paths: []
tolerance_cm: 8.0    # largest |peak - band| that counts as a match, cm^-1 (a row's own tolerance_cm may widen it)
categories: null     # e.g. [protein, lipid, nucleic_acid, carbohydrate, carotenoid, mineral]; null = all
