"""calibkit: kinematic calibration of industrial robots."""

__version__ = "0.1.0"
