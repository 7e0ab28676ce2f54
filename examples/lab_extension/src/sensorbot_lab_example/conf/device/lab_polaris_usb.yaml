# The lab's Polaris on a USB serial adapter.
name: polaris
url: /dev/ttyUSB0
baudrate: 9600
tracking_baudrate: 115200
timeout_s: 0.5
