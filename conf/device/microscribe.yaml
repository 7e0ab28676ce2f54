# MicroScribe G2X-style 5-joint tracking arm (seed §4.4.1). url as for polaris.
name: microscribe
url: ""
baudrate: 115200
timeout_s: 0.5            # per reply / packet
retries: 3
reconnect_attempts: 8
backoff_initial_s: 0.05
backoff_max_s: 1.0
