"""
Emulated motor boards: ROBOTIS X-series servos answering Protocol 2.0 on a pseudo-terminal.

``servo`` (one servo), ``faults`` (fault injection), ``pty_port`` (the serial line) and
``emulator`` (``MotorBoardEmulator``, which dispatches packets to them); docs/driver.md.
"""
