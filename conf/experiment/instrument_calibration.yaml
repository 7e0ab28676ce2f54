# @package _global_
# Calibrate every ramanchada2 instrument (folder + optical path) from its own standards: wavenumber axis from
# the Neon lamp and silicon's 520.45 cm^-1 band, intensity response from NIST SRM 2241 (785 nm) / 2242a (532 nm).
# `store` keeps the calibrations for the dataset option `calibrated` (e.g. dataset.calibrated=<store>). A run
# replaces the files of the groups it calibrates, each file whole, one run at a time (`<store>/.store.lock`);
# the option checks every file before a run, and that each intensity curve lies beside the wavenumber file it
# was stored with.
#   sensorbot experiment=instrument_calibration
defaults:
  - /dataset: ramanchada2
  - /declared/experiment/instrument_calibration@task
  - _self_

task:
  name: instrument_calibration
  neon: {material: neon}          # standards chosen by metadata (any column; a value or a list)
  silicon: {material: silicon}
  srm: {material: NIST_SRM}
  # one silicon zero per laser (dataset folder = provider, device and laser): its optical paths share it
  zero_by: [instrument]
  store: runs/instrument_calibration/ramanchada2
  wavenumber:
    poly_order: 2                 # correction polynomial in the instrument axis (532 nm lamps: few lines < 1440)
    max_offset: 20.0              # cm^-1, largest zero error searched
    match_tolerance: 2.0          # cm^-1
    reject_sigma: 3.0
    fit_half_width: 6.0           # cm^-1 around each line for the Gaussian fit
    prominence: 0.003             # of the tallest line
    min_lines: 6
    min_matched_fraction: 0.5     # of the 10 strongest lines found
    saturation_points: 3
    silicon_shift: 520.45         # cm^-1
    silicon_window: 25.0
    # stitched (multi-window) spectra: each detector window its own line through its Neon lines, where the
    # lines' leave-one-out miss says so (auto; always; never)
    windows: auto
    window_order: 1
    seam_step_change: 0.02        # relative change of the point spacing that marks a seam between windows
  intensity:
    dark: 0.0                     # counts; B&W Tek exports are dark-subtracted
    smooth_cm: 60.0
    median_points: 5
    laser_tolerance_nm: 3.0
    saturation_points: 3
    max_spacing_ratio: 1.3        # SRM vs its group's Neon point spacing: further apart is another grating
