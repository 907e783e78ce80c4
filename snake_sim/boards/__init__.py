"""Emulated motor boards: ROBOTIS X-series servos answering Protocol 2.0 on a pseudo-terminal."""
