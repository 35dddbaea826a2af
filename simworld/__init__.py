"""simworld: procedural towns rendered off-screen into paired ground/satellite views.

The library API (simworld.api) is available from the top level, imported on first use:
`simworld.load_town`, `simworld.Town`, `simworld.Pose`, `simworld.Pair`, `simworld.View`,
(`cross.to_batch` turns pairs into the batch CROSS consumes).
"""

from simworld.version import __version__

_API = ("load_town", "Town", "Pose", "Pair", "View")


def __getattr__(name: str):
    if name in _API:   # lazy: `import simworld` stays cheap (the CLI, the pytest plugin)
        from simworld import api
        return getattr(api, name)
    raise AttributeError(f"module 'simworld' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))


__all__ = ["__version__", *_API]
