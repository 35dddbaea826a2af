"""Resumable evaluation: the records of an unfinished `cross eval` kept batch by batch.

RUN/predictions-SPLIT.partial.jsonl holds a header line (what the records depend on: the
checkpoint file's sha256, the dataset's fingerprint, the evaluation config, the settings, the
sample cut) and then each finished batch's records followed by an end-of-batch line, appended
and flushed as they are made. A rerun with the same header keeps the whole batches (so the rest
is batched as before) and predicts only the rest, so an interrupted evaluation (a session's end,
a crash) loses at most one batch; any other header starts over.
The file is removed once predictions-SPLIT.jsonl is written; its header is then kept as
RUN/predictions-SPLIT.key.json (what those predictions were computed from), so an experiment
that asks again for the same evaluation reads the metrics instead of predicting again
(`finished_matches`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

END_OF_BATCH = "end_of_batch"   # the line after each batch's records (its record count)


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class PartialPredictions:
    """The partial file of one split: `kept` (records of the same header, in order) and
    `append` for new batches."""

    def __init__(self, path: Path, header: dict):
        self.path, self.header = Path(path), {"partial_predictions": header}
        self.kept: list[dict] = self._read()
        self._file = None

    def _read(self) -> list[dict]:
        if not self.path.is_file():
            return []
        lines = self.path.read_text().splitlines()
        try:
            if not lines or json.loads(lines[0]) != self.header:
                return []   # another checkpoint, dataset or setting list: start over
        except json.JSONDecodeError:
            return []
        kept, batch = [], []
        for line in lines[1:]:
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                break   # a torn last line: that batch is predicted again
            if END_OF_BATCH in d:
                kept += batch
                batch = []
            else:
                batch.append(d)
        return kept   # a batch without its end line is predicted again

    def open(self) -> None:
        """Rewrite the file as header + kept records (dropping a torn line), then append."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(self.header) + "\n" + self._batch_text(self.kept))
        os.replace(tmp, self.path)
        self._file = open(self.path, "a")

    @staticmethod
    def _batch_text(records: list[dict]) -> str:
        if not records:
            return ""
        return "".join(json.dumps(r) + "\n" for r in records) + \
            json.dumps({END_OF_BATCH: len(records)}) + "\n"

    def append(self, records: list[dict]) -> None:
        self._file.write(self._batch_text(records))
        self._file.flush()
        os.fsync(self._file.fileno())

    @property
    def key_path(self) -> Path:
        return self.path.with_name(self.path.name.replace(".partial.jsonl", ".key.json"))

    def finished_matches(self) -> bool:
        """Whether the split's finished predictions were made from this header."""
        try:
            return json.loads(self.key_path.read_text()) == self.header
        except (OSError, json.JSONDecodeError):
            return False

    def close(self, finished: bool) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        if finished:
            tmp = self.key_path.with_name(self.key_path.name + ".tmp")
            tmp.write_text(json.dumps(self.header, indent=1))
            os.replace(tmp, self.key_path)
            self.path.unlink(missing_ok=True)
