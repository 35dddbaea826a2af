"""simworld: procedural towns rendered off-screen into paired ground/satellite views."""

__version__ = "0.1.0"
