# @package _global_
# Automated scanning of a phantom with the emulated AESOP 1000, VERAX and Polaris (seed ch. 4, issue 8):
# fiducial registration, scan plan, acquisition, classification, OpenIGTLink markers, AR overlay.
#   sensorbot experiment=guidance_phantom                       # true robot model
#   sensorbot experiment=guidance_phantom robot=aesop1000_perturbed  # tracking with a wrong model
#   sensorbot experiment=guidance_phantom task.live_view.port=8050   # and open http://127.0.0.1:8050/ (live view)
defaults:
  - /robot: aesop1000                 # the model used for IK and tracking
  - /robot@world_robot: aesop1000     # the robot the emulator simulates (the truth)
  - /phantom: skull_plastics
  - /dataset: rampp
  - /feature: pca
  - /classifier: lda
  - /device@devices.robot: aesop        # driver settings; the url is the emulator's
  - /device@devices.spectrometer: verax
  - /device@devices.tracker: polaris
  - /declared/experiment/guidance_phantom@task
  - _self_

# Preprocessing of the in-run classifier (the acquired spectra are raw dark-corrected counts).
preprocess:
  steps:
    - name: normalize_minmax

devices:
  spectrometer:
    integration_time_us: 50000  # us
  tracker:
    tools:                      # the AR camera's passive marker, loaded from its ROM file
      - {rom: conf/device/tools/ar_camera_marker.rom, name: ar_camera}

task:
  name: guidance_phantom
  # task.model_uri=<run id> classifies with a model logged by raman_train instead of training on `train`.
  # A logged model must cover the spectrometer's 200-3200 cm^-1 axis and scale its input, e.g.
  #   sensorbot experiment=raman_train preprocess=snv 'task.resample={start: 210, stop: 3190, step: 4, mode: interpolate}'
  # A model on another axis is refused with the two ranges.
  train: {water: [FW, ref]}     # metadata filter: spectra the in-run classifier is trained on
  serve: {water: [SW]}          # spectra the emulated spectrometer serves (held out from training)
  axis_cm1: [210.0, 3190.0, 4.0]  # start, stop, step of the in-run model's axis, cm^-1
  image_in_base: {xyz: [650.0, 0.0, -100.0], euler_zyz: [0.0, 0.0, 0.0]}  # phantom pose in the robot base, mm/rad
  registration:                 # fiducial registration (seed §4.4.3); method closed_form | lm (seed)
    name: fiducial
    method: lm
    scale: false                # true: similarity (isotropic scale) instead of rigid
    outlier_factor: 4.0         # a fiducial whose leave-one-out error exceeds this x the refit's RMS FRE ...
    outlier_min_mm: 2.0         # ... and this many mm is excluded and the fit repeated
    max_outliers: 1
  velocity_limits: [200.0, 3.0, 3.0, 3.0, 3.0, 3.0]  # emulated AESOP joint speeds, mm/s and rad/s
  igtl_port: 18944              # OpenIGTLink server port for 3D Slicer (0 = any free port)
  ar:                           # AR overlay (seed §4.4.7); null to skip
    camera: {fx: 800.0, fy: 800.0, cx: 320.0, cy: 240.0, width: 640, height: 480}  # pixels
    tracker_in_image: {xyz: [0.0, -900.0, 600.0], euler_zyz: [0.0, 0.0, 0.0]}  # Polaris pose in image coords
    camera_in_marker: {xyz: [0.0, 0.0, 0.0], euler_zyz: [0.0, 0.0, 0.0]}       # hand-eye: camera in its marker frame
    tip_in_marker_mm: [0.0, 0.0, -120.0]  # the camera's touching tip in its marker frame (found by pivoting)
    eye_mm: [0.0, -160.0, 190.0]  # where the camera looks from (image coords)
    look_at_mm: [0.0, 0.0, 0.0]
    pivot_poses: 12
  live_view:                    # the browser view (sensorbot.guidance.live_view): spectrum, class, probe, markers
    port: null                  # null = off, 0 = any free port (see the log for the address)
    host: 127.0.0.1             # bind address (127.0.0.1: this machine only)
    max_rate_hz: 30             # at most this many updates a second per page (newer states replace older ones)
    wait_for_page_s: 0          # hold the session up to this long (s) for a page to open; 0 = start at once
