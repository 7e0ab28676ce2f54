# AESOP 1000-style positioning robot (seed §4.4.2). Its controller's protocol is not public; the driver
# speaks sensorbot's checked line protocol (src/sensorbot/devices/line_protocol.py).
name: aesop
url: ""
timeout_s: 0.5
retries: 3
reconnect_attempts: 8
backoff_initial_s: 0.05
backoff_max_s: 1.0
