# @package _global_
# A hand-held scan session (seed §4.4.1-4.4.6): the emulated MicroScribe arm follows a scripted operator
# who touches the phantom's fiducials (registration) and then the scan targets, pressing the pedal.
#   sensorbot experiment=guidance_session
#   sensorbot experiment=guidance_session task.trigger=scripted
#   sensorbot experiment=guidance_session 'task.arm_faults=[{kind: corrupt_byte, every: 50}]'
#   sensorbot experiment=guidance_session task.live_view.port=8050   # and open http://127.0.0.1:8050/ (live view)
defaults:
  - /robot: microscribe_g2x               # the arm model used for tracking (Table 5.9)
  - /robot@world_robot: microscribe_g2x   # the arm the emulator plays (the truth)
  - /phantom: skull_plastics
  - /dataset: rampp
  - /feature: pca
  - /classifier: lda
  - /device@devices.arm: microscribe    # driver settings; the url is the emulator's
  - /device@devices.spectrometer: verax
  - /declared/experiment/guidance_session@task
  - _self_

preprocess:
  steps:
    - name: normalize_minmax

devices:
  arm:
    timeout_s: 0.2              # per packet: a lost arm is noticed quickly
  spectrometer:
    integration_time_us: 50000  # us

task:
  name: guidance_session
  # task.model_uri=<run id> classifies with a model logged by raman_train instead of training on `train`.
  # A logged model must cover the spectrometer's 200-3200 cm^-1 axis and scale its input, e.g.
  #   sensorbot experiment=raman_train preprocess=snv 'task.resample={start: 210, stop: 3190, step: 4, mode: interpolate}'
  # A model on another axis is refused with the two ranges.
  train: {water: [FW, ref]}
  serve: {water: [SW]}          # spectra the emulated spectrometer serves
  axis_cm1: [210.0, 3190.0, 4.0]
  image_in_base: {xyz: [350.0, 0.0, -100.0], euler_zyz: [0.0, 0.0, 0.0]}  # phantom in the arm's base, mm/rad
  registration:                 # fiducial registration (seed §4.4.3); method closed_form | lm (seed)
    name: fiducial
    method: lm
    scale: false                # true: similarity (isotropic scale) instead of rigid
    outlier_factor: 4.0         # a fiducial whose leave-one-out error exceeds this x the refit's RMS FRE ...
    outlier_min_mm: 2.0         # ... and this many mm is excluded and the fit repeated
    max_outliers: 1
  igtl_port: 18944
  arm_faults: []                # fault injection on the arm's link
  live_view:                    # the browser view (sensorbot.guidance.live_view): spectrum, class, probe, markers
    port: null                  # null = off, 0 = any free port (see the log for the address)
    host: 127.0.0.1             # bind address (127.0.0.1: this machine only)
    max_rate_hz: 30             # at most this many updates a second per page (newer states replace older ones)
    wait_for_page_s: 0          # hold the session up to this long (s) for a page to open; 0 = start at once
