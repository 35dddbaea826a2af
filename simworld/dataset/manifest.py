"""Per-file hashes and the SPEC fingerprint of a dataset folder.

fingerprint = sha256 hex of the UTF-8 text with one line `<sha256 hex>  <relative path>\\n`
per file under the dataset root except the top-level dataset.json, sorted by path (what
`sha256sum` prints, sorted). Paths are relative, with '/' separators.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from simworld.dataset.io import is_temp_name, sha256_file
from simworld.dataset.layout import DATASET_JSON

WRITING_MARKER = ".simworld-writing.json"  # present while a dataset is being written


def list_files(root: str | Path, include_internal: bool = False) -> list[str]:
    """Sorted relative paths of every regular file under root except dataset.json.

    include_internal=False also leaves out the writer's own bookkeeping (temporary files of
    interrupted writes, the in-progress marker), which never belong to a finished dataset.
    Symlinks are listed as files (and hashed through) so nothing is silently skipped.
    """
    root = Path(root)
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        rel_dir = Path(dirpath).relative_to(root).as_posix()
        for name in filenames:
            rel = name if rel_dir == "." else f"{rel_dir}/{name}"
            if rel == DATASET_JSON:
                continue
            if not include_internal and (is_temp_name(name) or rel == WRITING_MARKER):
                continue
            out.append(rel)
    return sorted(out)


def hash_files(root: str | Path, paths: list[str] | None = None) -> dict[str, str]:
    """{relative path: sha256 hex} for `paths` (default: `list_files(root)`)."""
    root = Path(root)
    return {p: sha256_file(root / p) for p in (list_files(root) if paths is None else paths)}


def fingerprint_text(files: dict[str, str]) -> str:
    return "".join(f"{files[p]}  {p}\n" for p in sorted(files))


def fingerprint(files: dict[str, str]) -> str:
    """SPEC fingerprint of a {relative path: sha256 hex} mapping."""
    return hashlib.sha256(fingerprint_text(files).encode("utf-8")).hexdigest()
