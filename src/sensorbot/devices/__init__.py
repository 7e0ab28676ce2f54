"""Serial device drivers (pyserial) and their emulators (DESIGN §6).

One package per device (``polaris``, ``verax``, ``microscribe``, ``aesop``), each with its ``codec``,
``emulator`` and ``driver`` modules; shared by all: :mod:`~sensorbot.devices.link` (the link, its
settings and the retry policy), :mod:`~sensorbot.devices.emulator` (the emulator base, fault injection
and processes), :mod:`~sensorbot.devices.line_protocol`, :mod:`~sensorbot.devices.checksums` and
:mod:`~sensorbot.devices.ndi_rom`.
"""
