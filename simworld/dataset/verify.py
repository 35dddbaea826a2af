"""Re-hash a dataset against its dataset.json and name every missing, damaged or extra file.

The splits are checked too: plain sample ids, no id in two splits, and each listed sample's
own (hashed) meta.json says the split it is listed in, so the fingerprint covers the split
assignment through the meta files. Non-regular files and symlinks leaving the dataset are
named, never opened.

`verify(root)` returns a list of `Problem`s (empty = the dataset is intact); `report(problems)`
turns them into sentences for the command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from simworld.dataset.errors import DatasetError
from simworld.dataset.io import check_inside, read_json, sha256_file
from simworld.dataset.layout import DATASET_JSON, FORMAT_VERSION, META_JSON, SPLITS, sample_relpath
from simworld.dataset.manifest import fingerprint, list_files
from simworld.dataset.reader import split_problems

REQUIRED_KEYS = ("format_version", "generator", "scenario", "classes", "splits", "files",
                 "fingerprint")


@dataclass(frozen=True)
class Problem:
    kind: str    # 'missing' | 'damaged' | 'unexpected' | 'fingerprint' | 'dataset.json' | 'splits'
    path: str    # relative path ('dataset.json' for problems of the manifest itself)
    detail: str  # one sentence

    def __str__(self) -> str:
        return f"{self.kind:<12} {self.path}: {self.detail}"


def verify(root: str | Path) -> list[Problem]:
    """Every problem of the dataset at `root`, in path order (see module docstring)."""
    root = Path(root)
    if not root.is_dir():
        return [Problem("missing", ".", f"{root} is not a folder.")]
    try:
        doc = read_json(root / DATASET_JSON)
    except DatasetError as e:
        return [Problem("dataset.json", DATASET_JSON, str(e))]
    if not isinstance(doc, dict):
        return [Problem("dataset.json", DATASET_JSON, "is not a JSON object.")]
    problems = [Problem("dataset.json", DATASET_JSON, f"missing key '{k}'.")
                for k in REQUIRED_KEYS if k not in doc]
    files = doc.get("files")
    if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()):
        return problems + [Problem("dataset.json", DATASET_JSON, "'files' is not a {path: sha256} map.")]
    if doc.get("format_version") != FORMAT_VERSION:
        problems.append(Problem("dataset.json", DATASET_JSON,
                                f"format_version is {doc.get('format_version')!r}, expected {FORMAT_VERSION}."))
    splits = doc.get("splits")
    if isinstance(splits, dict):
        for name in splits:
            if name not in SPLITS:
                problems.append(Problem("dataset.json", DATASET_JSON, f"unknown split {name!r}."))
    on_disk = set(list_files(root, include_internal=True))
    actual: dict[str, str] = {}
    for rel in sorted(set(files) | on_disk):
        if rel not in on_disk:
            problems.append(Problem("missing", rel, "listed in dataset.json but not on disk."))
            continue
        if rel not in files:
            problems.append(Problem("unexpected", rel, "on disk but not listed in dataset.json."))
            continue
        try:
            check_inside(root, root / rel)
            actual[rel] = sha256_file(root / rel)
        except DatasetError as e:
            problems.append(Problem("damaged", rel, str(e)))
            continue
        if actual[rel] != files[rel]:
            problems.append(Problem("damaged", rel, f"sha256 {actual[rel][:12]}... differs from "
                                                    f"dataset.json's {files[rel][:12]}...."))
    problems += _split_problems(root, splits, actual)
    stored = doc.get("fingerprint")
    if stored != fingerprint(files):
        problems.append(Problem("fingerprint", DATASET_JSON,
                                "the stored fingerprint does not match the listed file hashes."))
    return problems


def _split_problems(root: Path, splits, intact: dict[str, str]) -> list[Problem]:
    """Problems of the split assignment (`reader.split_problems`, then each listed sample's
    meta.json against its split; meta files are read only if they hashed intact)."""
    if not isinstance(splits, dict):
        return [Problem("splits", DATASET_JSON, "'splits' is not a {split: [sample id]} map.")]
    sentences, owner = split_problems(splits)
    out = [Problem("splits", DATASET_JSON, s) for s in sentences]
    for sid, name in owner.items():
        rel = sample_relpath(sid, META_JSON)
        if rel not in intact:
            continue    # missing or damaged: named above
        try:
            meta = read_json(root / rel)
        except DatasetError as e:
            out.append(Problem("damaged", rel, str(e)))
            continue
        if not isinstance(meta, dict) or meta.get("split") != name:
            said = meta.get("split") if isinstance(meta, dict) else None
            out.append(Problem("splits", rel, f"says split {said!r} but dataset.json lists "
                                              f"the sample in {name!r}."))
    return out


def report(problems: list[Problem], root: str | Path = "") -> str:
    """Human-readable text: one line per problem and a closing sentence."""
    if not problems:
        return f"{root}: OK, every file matches dataset.json." if root else "OK"
    kinds: dict[str, int] = {}
    for p in problems:
        kinds[p.kind] = kinds.get(p.kind, 0) + 1
    summary = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()))
    lines = [f"{'problem':<12} path: detail"] + [str(p) for p in problems]
    lines.append(f"{root or 'dataset'}: {len(problems)} problem(s) ({summary}).")
    return "\n".join(lines)


def run(root: str | Path, echo=print) -> int:
    """What `simworld verify DATASET` does: print the report, return the exit status (0 = OK)."""
    problems = verify(root)
    echo(report(problems, root))
    return 1 if problems else 0
