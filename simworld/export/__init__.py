"""Exporters: the town scene as USD (`usd`), town.json and the settled MJCF (`simworld.town.io`),
and public dataset layouts (`vigor`, ...).

Names are resolved lazily so `import simworld.export.vigor` does not pull in pxr or MuJoCo.
"""

_LAZY = {
    "write_scene_usd": ("simworld.export.usd", "write_scene_usd"),
    "read_usd_triangles": ("simworld.export.usd", "read_usd_triangles"),
    "scene_usd_bytes": ("simworld.export.usd", "scene_usd_bytes"),
    "write_town_json": ("simworld.town.io", "write_town_json"),
    "town_files": ("simworld.town.io", "town_files"),
    "write_mjcf": ("simworld.town.io", "write_mjcf"),
}

__all__ = list(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'simworld.export' has no attribute {name!r}")
