# VERAX-style Raman spectrometer (seed §4.4.4: 785 nm, fibre probe). Its real protocol is not public;
# the driver speaks sensorbot's checked line protocol (src/sensorbot/devices/line_protocol.py).
name: verax
url: ""
integration_time_us: 100000   # 0.1 s; the seed needed 5-10 s on tissue
timeout_s: 0.5                # per reply, on top of the integration time
retries: 3
reconnect_attempts: 8
backoff_initial_s: 0.05
backoff_max_s: 1.0
