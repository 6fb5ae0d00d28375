"""kejia-arm: planning and control for the six-joint harmonic-drive arm."""

__version__ = "0.1.0"
