# Mouse colon tissue (GPL-3.0): 753 mean spectra x 696 points (400-1790 cm^-1, step 2), already despiked,
# wavenumber-calibrated and baseline-corrected. Labels: Normal / Adenom / Karzinom / Hp; metadata mouse (144 mice).
name: mouse_colon
path: ../shared/data/mice_colon/DATA_dp_wc_bc.RData   # relative to the repository root, or absolute
classes: null   # e.g. [Normal, Adenom, Karzinom] to drop Hp
