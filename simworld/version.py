"""The package version (recorded in every dataset.json)."""

__version__ = "0.1.0"
