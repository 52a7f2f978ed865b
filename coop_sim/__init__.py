"""coop-sim: prediction-level human-vehicle cooperation in automated highway driving."""

__version__ = "0.1.0"
