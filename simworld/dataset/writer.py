"""`DatasetWriter`: atomic samples, --resume, town files and dataset.json with the fingerprint.

Completion protocol. A sample's files are written one by one (each atomically); meta.json is
written last and lists the sha256 of every other file of the sample under `files`. So:

- a crash before meta.json leaves a sample without meta.json: incomplete, redone by --resume;
- `is_complete` also re-hashes the files against meta.json, so a sample whose files were
  damaged or half-replaced afterwards is redone too;
- so a sample's files are written atomically but not fsync'd one by one (a machine crash
  that loses or truncates one is caught by that hash); `finalize` syncs the filesystem once,
  then writes dataset.json last of all, after every file is hashed.

While a dataset is being written its root holds the hidden marker `.simworld-writing.json`
(the scenario digest), which identifies a resumable folder before dataset.json exists; it is
not part of the fingerprint and is removed once dataset.json is in place.

Processes: `DatasetWriter(root)` does no checks and holds no handles, so worker processes can
construct or unpickle one and write distinct samples in parallel. The main process calls
`DatasetWriter.create(...)` once to vet the output folder; it also takes an exclusive
`flock` on the folder (held by that process until `finalize`), so a second writer of the same
folder is refused with the holder's PID instead of racing it.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
from pathlib import Path

from simworld.classes import CLASSES
from simworld.dataset.errors import DatasetError
from simworld.dataset.io import (
    ENCODING, atomic_write_bytes, atomic_write_json, check_deflate_version, encode_json,
    encode_npy, encode_png, is_temp_name, read_json, sha256_bytes, sha256_file, sync_filesystem,
)
from simworld.dataset.layout import (
    DATASET_JSON, FORMAT_VERSION, META_JSON, SAMPLES_DIR, SPLITS, TOWN_FILES, SampleData, check_id,
    sample_dir, town_dir, town_relpath, validate_meta,
)
from simworld.dataset.manifest import WRITING_MARKER, fingerprint, hash_files
from simworld.stages import stage

GENERATOR_NAME = "simworld"

_LOCKS: dict[str, int] = {}   # resolved dataset folder -> the descriptor holding its flock


def _lock_holder(fd: int) -> str:
    """The PID holding a flock on the file of `fd`, read from /proc/locks (Linux), or '?'."""
    st = os.fstat(fd)
    want = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    try:
        for line in Path("/proc/locks").read_text().splitlines():
            parts = line.split()
            if "FLOCK" in parts and len(parts) > 5 and parts[5] == want:
                return parts[4]
    except OSError:
        pass
    return "?"


def lock_folder(root: Path) -> None:
    """Take the exclusive writer lock of dataset folder `root` (once per process)."""
    key = str(Path(root).resolve())
    if key in _LOCKS:
        return
    fd = os.open(key, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _lock_holder(fd)
        os.close(fd)
        raise DatasetError(f"{root}: another process (PID {holder}) is writing this dataset; "
                           f"wait for it to finish or choose another --out.") from None
    _LOCKS[key] = fd


def unlock_folder(root: Path) -> None:
    fd = _LOCKS.pop(str(Path(root).resolve()), None)
    if fd is not None:
        os.close(fd)   # closing the descriptor releases the flock


def scenario_digest(scenario: dict) -> str:
    """sha256 of the canonical JSON of a resolved scenario (what 'same scenario' means)."""
    try:
        text = json.dumps(scenario, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as e:
        raise DatasetError(f"the resolved scenario is not plain JSON data ({e}).") from None
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def encode_sample(sample: SampleData) -> dict[str, bytes]:
    """{file name: bytes} of a sample in write order, meta.json (with `files` hashes) last."""
    sample.validate()
    out: dict[str, bytes] = {}
    with stage("encode"):
        for spec, array in sample.arrays().values():
            out[spec.name] = encode_npy(array) if spec.kind == "f32" else encode_png(array)
    meta = {k: v for k, v in sample.meta.items() if k != "files"}
    with stage("hash"):
        meta["files"] = {name: sha256_bytes(b) for name, b in out.items()}
    out[META_JSON] = encode_json(meta)
    return out


class DatasetWriter:
    """Writes one dataset folder (SPEC section 3). See the module docstring for the protocol."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    # -- the output folder -------------------------------------------------------------------

    @classmethod
    def create(cls, root: str | Path, scenario: dict, *, resume: bool = False) -> "DatasetWriter":
        """Vet `root` for writing the dataset of `scenario` and return a writer.

        An absent or empty folder is started fresh. A non-empty folder is accepted only with
        resume=True and only if it is a simworld dataset (finished or in progress) of the same
        resolved scenario; otherwise DatasetError, and nothing in the folder is touched.
        """
        root = Path(root)
        check_deflate_version()
        digest = scenario_digest(scenario)
        if root.exists() and not root.is_dir():
            raise DatasetError(f"{root}: exists and is not a folder; choose a folder for --out.")
        if root.is_dir():   # before any check: a second writer must not see a half-made folder
            lock_folder(root)
        try:
            cls._vet(root, digest, resume)
        except DatasetError:
            unlock_folder(root)
            raise
        root.mkdir(parents=True, exist_ok=True)
        lock_folder(root)
        marker = root / WRITING_MARKER
        if not marker.exists():
            atomic_write_json(marker, {"format_version": FORMAT_VERSION, "scenario_digest": digest,
                                       "encoding": ENCODING})
        return cls(root)

    @classmethod
    def _vet(cls, root: Path, digest: str, resume: bool) -> None:
        if root.is_dir() and any(root.iterdir()):
            found = cls._digest_on_disk(root)
            if found is None:
                raise DatasetError(f"{root}: the folder is not empty and is not a simworld dataset; "
                                   f"choose an empty or new folder for --out.")
            if not resume:
                raise DatasetError(f"{root}: the folder already holds a dataset; pass --resume to "
                                   f"continue it or choose an empty folder for --out.")
            if found != digest:
                raise DatasetError(f"{root}: the folder holds a dataset of a different scenario "
                                   f"(or seed), so it cannot be resumed; choose another --out.")
            marker = root / WRITING_MARKER
            if marker.is_file():   # in progress: its samples must not mix two encodings
                was = (read_json(marker) or {}).get("encoding", {"png_zlib_level": 6})
                if was != ENCODING:
                    raise DatasetError(
                        f"{root}: this unfinished dataset was started by a simworld that writes "
                        f"samples with {was}, this one with {ENCODING}; finish it with that "
                        f"version or generate into a new --out (the bytes would mix).")

    @staticmethod
    def _digest_on_disk(root: Path) -> str | None:
        """Scenario digest of the dataset in `root` (marker first, then dataset.json), or None."""
        for name, key in ((WRITING_MARKER, "scenario_digest"), (DATASET_JSON, "scenario")):
            path = root / name
            if path.is_file():
                try:
                    doc = read_json(path)
                except DatasetError:
                    continue
                if isinstance(doc, dict) and key in doc:
                    value = doc[key]
                    return value if key == "scenario_digest" else scenario_digest(value)
        return None

    def clean_temp(self) -> int:
        """Delete temporary files left by interrupted writes; returns how many."""
        n = 0
        for dirpath, _, filenames in os.walk(self.root):
            for name in filenames:
                if is_temp_name(name):
                    try:
                        os.unlink(os.path.join(dirpath, name))
                        n += 1
                    except FileNotFoundError:
                        pass
        return n

    # -- samples -----------------------------------------------------------------------------

    def write_sample(self, sample: SampleData) -> str:
        """Write every file of `sample` atomically, meta.json last. Returns the sample id.

        Rewriting a sample first removes its meta.json (so it reads incomplete until done) and
        any file the new sample does not have (e.g. semi-positive tiles of an older version);
        files already holding exactly the new bytes (hash-checked) are kept, not rewritten.
        """
        files = encode_sample(sample)
        with stage("write"):
            return self._write_files(sample.sample_id, files)

    def _write_files(self, sid: str, files: dict[str, bytes]) -> str:
        d = sample_dir(self.root, sid)
        d.mkdir(parents=True, exist_ok=True)
        (d / META_JSON).unlink(missing_ok=True)
        for p in d.iterdir():
            if p.name not in files:
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        for name, data in files.items():  # dict order: meta.json comes last
            path = d / name
            # --resume redoing a partial sample: files already there with the right bytes stay
            if name != META_JSON and path.is_file() and path.stat().st_size == len(data) \
                    and sha256_file(path) == sha256_bytes(data):
                continue
            # no fsyncs per sample: what a machine crash loses or truncates fails its hash in
            # meta.json, so --resume (is_complete) and finalize redo or refuse it; the dataset
            # is made durable once, before dataset.json (finalize)
            atomic_write_bytes(path, data, durable=False)
        return sid

    def is_complete(self, sample_id: str) -> bool:
        """True iff meta.json is valid and every file it lists is there with its hash, and the
        folder holds nothing else. What --resume skips; anything else is redone."""
        check_id(sample_id, "sample id")
        d = sample_dir(self.root, sample_id)
        try:
            meta = validate_meta(read_json(d / META_JSON), str(d / META_JSON))
        except DatasetError:
            return False
        listed = meta.get("files")
        if meta["sample_id"] != sample_id or not isinstance(listed, dict) or not listed:
            return False
        present = {p.name for p in d.iterdir() if not is_temp_name(p.name)} - {META_JSON}
        if present != set(listed):
            return False
        try:
            return all(sha256_file(d / name) == h for name, h in listed.items())
        except DatasetError:
            return False

    def pending(self, sample_ids) -> list[str]:
        """The ids among `sample_ids` that are not complete (what --resume must (re)write)."""
        return [sid for sid in sample_ids if not self.is_complete(sid)]

    def sample_ids_on_disk(self) -> list[str]:
        d = self.root / SAMPLES_DIR
        return sorted(p.name for p in d.iterdir() if p.is_dir()) if d.is_dir() else []

    # -- towns -------------------------------------------------------------------------------

    def write_town_files(self, town_id: str, files: dict[str, bytes]) -> None:
        """Write towns/TOWN_ID/NAME for each {NAME: bytes} (e.g. scene.usdc, town.json)."""
        check_id(town_id, "town id")
        d = town_dir(self.root, town_id)
        for name, data in files.items():
            if "/" in name or "\\" in name or name in ("", ".", "..") or is_temp_name(name):
                raise DatasetError(f"town file name {name!r} must be a plain file name.")
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise DatasetError(f"towns/{town_id}/{name}: expected bytes, got {type(data).__name__}.")
            atomic_write_bytes(d / name, bytes(data))

    def has_town_files(self, town_id: str, names) -> bool:
        d = town_dir(self.root, town_id)
        return all((d / n).is_file() for n in names)

    # -- dataset.json ------------------------------------------------------------------------

    def finalize(self, scenario_resolved: dict, splits: dict[str, list[str]],
                 generator_version: str, extra: dict | None = None, *,
                 require_towns: bool = True) -> dict:
        """Hash every file, check the samples, write dataset.json last (atomically).

        splits: {name: [sample ids]} with names among train, val, test_same, test_cross (all
        four are written; missing ones as empty lists). Every listed sample must be complete
        and say the same split in its meta.json; every sample folder must be listed.
        extra: more top-level keys (e.g. {"libraries": {...}}), refused if they clash.
        require_towns: every town a sample names must have towns/TOWN_ID/{scene.usdc,
        town.json} (SPEC); False only for partial test fixtures.
        Returns the dataset.json dict.
        """
        found = self._digest_on_disk(self.root)
        if found is not None and found != scenario_digest(scenario_resolved):
            raise DatasetError(f"{self.root}: finalize got a different scenario from the one this "
                               f"dataset was started with.")
        unknown = set(splits) - set(SPLITS)
        if unknown:
            raise DatasetError(f"unknown split name(s) {sorted(unknown)}; expected {list(SPLITS)}.")
        full = {name: [check_id(s, f"split {name}: sample id") for s in splits.get(name, [])]
                for name in SPLITS}
        owner: dict[str, str] = {}
        for name, ids in full.items():
            for sid in ids:
                if sid in owner:
                    raise DatasetError(f"sample {sid!r} is listed in both split {owner[sid]!r} "
                                       f"and {name!r}.")
                owner[sid] = name
        on_disk = set(self.sample_ids_on_disk())
        stray = sorted(on_disk - set(owner))
        if stray:
            raise DatasetError(f"{self.root / SAMPLES_DIR / stray[0]}: sample folder is in no split "
                               f"({len(stray)} such); remove it or list it in a split.")
        self.clean_temp()
        files = hash_files(self.root)
        for sid, name in owner.items():
            meta_path = sample_dir(self.root, sid) / META_JSON
            if sid not in on_disk or not meta_path.is_file():
                raise DatasetError(f"{meta_path}: sample {sid!r} of split {name!r} is missing or "
                                   f"incomplete; run generate with --resume.")
            meta = validate_meta(read_json(meta_path), str(meta_path))
            listed = meta.get("files") or {}
            rel = f"{SAMPLES_DIR}/{sid}/"
            have = {p[len(rel):]: h for p, h in files.items() if p.startswith(rel)}
            have.pop(META_JSON, None)
            if have != listed:
                raise DatasetError(f"{meta_path}: the sample's files do not match the hashes in its "
                                   f"meta.json (incomplete or damaged); run generate with --resume.")
            if meta["split"] != name:
                raise DatasetError(f"{meta_path}: says split {meta['split']!r} but the sample is "
                                   f"listed in split {name!r}.")
            if require_towns:
                for tf in TOWN_FILES:
                    if town_relpath(meta["town_id"], tf) not in files:
                        raise DatasetError(f"{self.root / town_relpath(meta['town_id'], tf)}: is "
                                           f"missing (sample {sid!r} is in this town).")
        sync_filesystem(self.root)   # every sample on disk before the marker that says done
        doc = {
            "format_version": FORMAT_VERSION,
            "generator": {"name": GENERATOR_NAME, "version": str(generator_version)},
            "scenario": scenario_resolved,
            "classes": {str(k): v for k, v in sorted(CLASSES.items())},
            "splits": full,
            "files": files,
            "fingerprint": fingerprint(files),
            "encoding": ENCODING,
        }
        for k, v in (extra or {}).items():
            if k in doc:
                raise DatasetError(f"finalize: extra key {k!r} clashes with a dataset.json key.")
            doc[k] = v
        atomic_write_json(self.root / DATASET_JSON, doc)
        (self.root / WRITING_MARKER).unlink(missing_ok=True)
        unlock_folder(self.root)
        return doc
