"""Public dataset layouts written from a finished dataset: VIGOR (`vigor`, the CCVPE / FG2
loaders) and KITTI (`kitti`, the HighlyAccurate loader, with satmaps rendered by `satmap`).
The town's own files (scene.usdc, town.json, the settled MJCF) are `simworld.town.io`'s.
"""
