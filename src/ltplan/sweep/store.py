"""Results that survive: one row per finished case, appended to ``results.csv`` as it finishes and
mirrored to ``results.parquet`` (pyarrow); ``--resume`` skips the cases already in the CSV.

The CSV is the journal: each row is written, flushed and fsync'ed when its case finishes, so an
interrupt, a SIGTERM or a crash loses no finished case (a row cut short by a kill is dropped on
resume and its case runs again). The Parquet file is rewritten from the CSV atomically (written
to a temporary file, then renamed) at most every ``parquet_every_s`` seconds and when the store
is closed, so it is always a complete, readable file.

``sweep.json`` in the same folder names the sweep (the SHA-256 of its file) and its case ids; a
resumed sweep must be the same sweep.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path

from ..errors import InputError

CSV_NAME, PARQUET_NAME, MANIFEST_NAME = "results.csv", "results.parquet", "sweep.json"
#: Text columns of the result table (the rest are numbers, except the two booleans).
TEXT_COLUMNS = ("case_id", "planner", "plant", "outcome", "run_outcome", "worker", "error")
BOOL_COLUMNS = ("collision", "within_road")


class ResultStore:
    """The result files of one sweep in ``out_dir`` with the columns ``columns``.

    ``resume``: keep the rows already there (they must come from the sweep with ``digest``);
    otherwise a folder that already holds results is an error.
    """

    def __init__(self, out_dir: Path, columns: list[str], digest: str, case_ids: list[str], name: str,
                 resume: bool = False, parquet_every_s: float = 2.0):
        self.dir = Path(out_dir)
        self.columns = list(columns)
        self.csv_path = self.dir / CSV_NAME
        self.parquet_path = self.dir / PARQUET_NAME
        self.parquet_every_s = parquet_every_s
        self._last_parquet = 0.0
        self._dirty = False
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / MANIFEST_NAME
        if self.csv_path.exists() and self.csv_path.stat().st_size > 0:
            if not resume:
                raise InputError("--out", "", f"{self.csv_path} already holds results: give --resume to go on, "
                                 "or another --out")
            if manifest.exists():
                old = json.loads(manifest.read_text(encoding="utf-8"))
                if old.get("digest") != digest:
                    raise InputError("--resume", "", f"{self.dir} holds the results of another sweep "
                                     f"({old.get('name', '?')}, a different sweep file)")
            self.done = self._repair_and_read()
        else:
            self.done = {}
            with self.csv_path.open("w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.columns)
        manifest.write_text(json.dumps({"name": name, "digest": digest, "cases": len(case_ids),
                                        "case_ids": case_ids}, indent=1) + "\n", encoding="utf-8")
        self._file = self.csv_path.open("a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)

    def _repair_and_read(self) -> dict[str, dict]:
        """The finished rows by case id; a last line cut short by a kill is removed first."""
        data = self.csv_path.read_bytes()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with self.csv_path.open("r+b") as f:
                f.truncate(cut)
        with self.csv_path.open(newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header != self.columns:
                raise InputError("--resume", "", f"{self.csv_path} has other columns than this sweep's results")
            rows = {}
            for values in reader:
                if len(values) == len(header):
                    row = dict(zip(header, values))
                    rows[row["case_id"]] = row
        return rows

    def append(self, row: dict) -> None:
        """Write one finished case (flushed and synced to disk before this returns)."""
        self._writer.writerow([_cell(row.get(c, "")) for c in self.columns])
        self._file.flush()
        os.fsync(self._file.fileno())
        self.done[row["case_id"]] = row
        self._dirty = True
        if time.monotonic() - self._last_parquet >= self.parquet_every_s:
            self.write_parquet()

    def write_parquet(self) -> None:
        """Rewrite results.parquet from the CSV (atomic rename)."""
        frame = read_results(self.csv_path)
        tmp = self.parquet_path.with_suffix(".parquet.tmp")
        frame.to_parquet(tmp, engine="pyarrow", index=False)
        os.replace(tmp, self.parquet_path)
        self._last_parquet = time.monotonic()
        self._dirty = False

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
        if self._dirty or not self.parquet_path.exists():
            self.write_parquet()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def read_results(path: Path):
    """The result table (pandas DataFrame) from ``results.csv`` or ``results.parquet``."""
    import pandas as pd

    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    frame = pd.read_csv(path, dtype={c: str for c in TEXT_COLUMNS}, keep_default_na=False,
                        na_values={c: [""] for c in _numeric_columns(path)})
    for c in BOOL_COLUMNS:
        if c in frame:
            frame[c] = frame[c].map({"True": True, "False": False, True: True, False: False}).astype("boolean")
    return frame


def _numeric_columns(path: Path) -> list[str]:
    with Path(path).open(newline="", encoding="utf-8") as f:
        header = next(csv.reader(f), [])
    return [c for c in header if c not in TEXT_COLUMNS and c not in BOOL_COLUMNS]
