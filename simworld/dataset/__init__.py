"""The on-disk dataset of SPEC section 3 and everything that reads or derives from it.

- `layout`: file names and paths, `SampleData`, `build_meta` / `validate_meta` (meta.json).
- `io`: deterministic PNG / .npy / JSON encoders, atomic writes, readers naming bad files.
- `manifest`: per-file sha256 and the SPEC fingerprint.
- `writer`: `DatasetWriter` (atomic samples, --out vetting, --resume, town files, dataset.json).
- `verify`: re-hash a dataset against its dataset.json (`verify`, `report`).
- `reader`: dataset.json, meta.json and sample arrays back from disk.
- `derive`: experiment-time noisy initial poses and a simulated monocular depth prior.
- `loader`: `CrossViewDataset` (torch) at a training resolution, HDF5 cache, `collate`.
- `georef`: fake lat/lon and ortho resampling shared by `simworld.export.vigor` / `.kitti`.
- `synthetic`: procedural stand-in samples for tests and benchmarks.

Every failure on user data is a `DatasetError` whose message names the file.
"""

from simworld.dataset.errors import DatasetError

__all__ = ["DatasetError"]
