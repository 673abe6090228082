"""The outcome file of a sweep: Parquet, one row group per write, each written atomically.

A sweep folder keeps its outcomes in two places:

``outcomes.parquet``
    The merged outcomes: one row per finished sample, columns ``index``
    (int64), ``ok`` (bool), ``error`` (string, null when ok) and one column per
    metric (null where a sample has no such metric).  Metrics are kept in
    single precision (float32, 7 significant digits: :func:`stored_metrics`
    rounds every value once, when it is computed, so memory and disk agree
    bit for bit); that is over 1000 times finer than the integrator's default
    relative tolerance (3e-4), and it is what makes a landing take under 200
    bytes (41 of the benchmark's 58 metrics vary continuously; in float64
    they alone take 330 bytes).  A value outside float32's range stays
    float64, and so does its column.  The
    parameter values are not repeated here: they are in ``samples.csv``
    (``index`` joins the two).  Read it in one line with pandas, polars or
    DuckDB (see the README).
``outcomes.parts/part-NNNNNNNN.parquet``
    While a sweep runs, the records of the tasks finished since the last write
    become one part file (one row group; the sweep decides when to write, see
    :class:`wobblingmass.analysis.sweep._Log`), written to a temporary file,
    ``fsync``'d and renamed into place, so a part is either whole or absent
    whatever kills the process.
    When a run ends (finished, Ctrl-C or an error) and every
    :data:`MERGE_EVERY` parts, the parts are merged into ``outcomes.parquet``
    (again a temporary file and a rename, row groups of up to
    :data:`ROW_GROUP` rows: a row group per task would cost more in Parquet
    metadata than the data); the merged file records the last
    part number it holds (``wobblingmass.parts_upto`` in its key-value
    metadata), so parts left behind by a kill between the rename and their
    deletion are recognised and removed, never counted twice.

Records are read in write order (the merged file, then the parts by number);
the first record of an index wins.  A folder written by an older version
(``outcomes.jsonl``) is read as well; a resumed sweep moves its records into
the Parquet file and removes the JSONL file.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wobblingmass._files import TEMP_MARK, _umask, temp_file
from wobblingmass.errors import DataError

OUTCOMES_FILE = "outcomes.parquet"
PARTS_DIR = "outcomes.parts"
LEGACY_LOG = "outcomes.jsonl"
#: parts merged into ``outcomes.parquet`` during a run after this many
MERGE_EVERY = 256
#: rows per row group of the merged file
ROW_GROUP = 65536
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_UPTO = b"wobblingmass.parts_upto"
_PART = re.compile(r"part-(\d{8})\.parquet")
_FIXED = ("index", "ok", "error")
#: how every file is written: zstd over byte-stream-split floats (the exponent and high
#: mantissa bytes of neighbouring rows compress together); no dictionary (it would
#: take the place of the byte-stream split), no statistics (metadata per column)
_WRITE = {
    "compression": "zstd",
    "compression_level": 9,
    "use_dictionary": False,
    "write_statistics": False,
}


def _pa():
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa, pq


class OutcomeStore:
    """The outcome files of one sweep folder (see the module docstring)."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        self.path = self.folder / OUTCOMES_FILE
        self.parts = self.folder / PARTS_DIR
        self.legacy = self.folder / LEGACY_LOG
        self._seq: int | None = None  # the last part number (found on the first append)
        self._since_merge = 0

    # ------------------------------------------------------------------ reading

    def _upto(self) -> int:
        if not self.path.exists():
            return 0
        _, pq = _pa()
        meta = self._read_meta(self.path, pq)
        return int((meta.metadata or {}).get(_UPTO, b"0"))

    def _read_meta(self, path: Path, pq):
        try:
            return pq.read_metadata(path)
        except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ...
            raise DataError(f"{path}: not a readable Parquet outcome file: {exc}") from None

    def _part_files(self, after: int = 0) -> list[tuple[int, Path]]:
        if not self.parts.is_dir():
            return []
        found = []
        for p in self.parts.iterdir():
            m = _PART.fullmatch(p.name)
            if m and int(m.group(1)) > after:
                found.append((int(m.group(1)), p))
        return sorted(found)

    def _tables(self) -> list[tuple[Path, Any]]:
        _, pq = _pa()
        out = []
        upto = self._upto()
        for path in ([self.path] if self.path.exists() else []) + [
            p for _, p in self._part_files(upto)
        ]:
            try:
                out.append((path, pq.read_table(path)))
            except Exception as exc:
                raise DataError(f"{path}: not a readable Parquet outcome file: {exc}") from None
        return out

    def indices(self) -> list[int]:
        """The index of every stored row in write order, repeats included (for checks)."""
        out = [i for _, t in self._tables() for i in t.column("index").to_pylist()]
        if self.legacy.exists():
            data = self.legacy.read_bytes()
            lines = data[: data.rfind(b"\n") + 1].splitlines()
            out += [json.loads(line)["index"] for line in lines if line.strip()]
        return out

    def read(self, n: int | None, legacy: bool = True) -> dict[int, dict[str, Any]]:
        """Records by index (``index``, ``ok``, ``error`` or ``metrics``), first of each wins.

        Includes the records of an old ``outcomes.jsonl`` not in the Parquet files.
        """
        records: dict[int, dict[str, Any]] = {}
        for path, table in self._tables():
            missing = [c for c in ("index", "ok") if c not in table.column_names]
            if missing:
                raise DataError(f"{path}: no column {missing[0]!r}: not a sweep outcome file")
            metrics = [c for c in table.column_names if c not in _FIXED]
            cols = {c: table.column(c).to_pylist() for c in table.column_names}
            for row, index in enumerate(cols["index"]):
                if not isinstance(index, int) or index < 0 or (n is not None and index >= n):
                    raise DataError(
                        f"{path}: row {row}: index = {index!r}: expected a sample number "
                        f"0..{'n-1' if n is None else n - 1}"
                    )
                if index in records:
                    continue
                if cols["ok"][row]:
                    rec = {
                        "index": index,
                        "ok": True,
                        "metrics": {m: cols[m][row] for m in metrics if cols[m][row] is not None},
                    }
                else:
                    error = cols["error"][row] if "error" in cols else None
                    rec = {"index": index, "ok": False, "error": error or "failed"}
                records[index] = rec
        if legacy:
            for index, rec in read_jsonl(self.legacy, n)[0].items():
                records.setdefault(index, rec)
        return records

    # ------------------------------------------------------------------ writing

    def reset(self) -> None:
        """An empty store (a new sweep): remove empty files left from an earlier start."""
        self.path.unlink(missing_ok=True)
        for _, p in self._part_files():
            p.unlink()
        self._clean_temp()
        self.legacy.unlink(missing_ok=True)
        self._seq = 0

    def reopen(self, n: int) -> dict[int, dict[str, Any]]:
        """Prepare to append after a kill or stop: tidy the parts, adopt an old JSONL log."""
        self._clean_temp()
        upto = self._upto()
        for seq, p in self._part_files():
            if seq <= upto:  # merged already (a kill before the parts were deleted)
                p.unlink()
        parts = self._part_files()
        self._seq = max([upto, *(s for s, _ in parts)])
        records = self.read(n, legacy=False)
        if self.legacy.exists():
            old, _ = read_jsonl(self.legacy, n)
            new = [rec for i, rec in old.items() if i not in records]
            self.append(new)  # durable (fsync'd) before the old log goes
            records.update((r["index"], r) for r in new)
            self.legacy.unlink()
        return records

    def append(self, records: Sequence[Mapping[str, Any]]) -> None:
        """One part file (one row group) holding ``records``, written atomically."""
        if not records:
            return
        self.parts.mkdir(parents=True, exist_ok=True)
        if self._seq is None:
            self._seq = max([self._upto(), *(s for s, _ in self._part_files())])
        self._seq += 1
        table = _table(records)
        _atomic_parquet(table, self.parts / f"part-{self._seq:08d}.parquet", None)
        self._since_merge += 1
        if self._since_merge >= MERGE_EVERY:
            self.merge()

    def merge(self) -> None:
        """Merge the parts into ``outcomes.parquet`` (atomic) and delete them."""
        pa, _ = _pa()
        parts = self._part_files(self._upto())
        if not parts:
            return
        tables = self._tables()
        upto = parts[-1][0]
        table = pa.concat_tables([t for _, t in tables], promote_options="permissive")
        _atomic_parquet(table, self.path, {_UPTO: str(upto).encode()}, ROW_GROUP)
        for _, p in parts:
            p.unlink()
        try:
            self.parts.rmdir()
        except OSError:
            pass
        self._since_merge = 0

    def _clean_temp(self) -> None:
        """Remove the temporary files of writes cut short by a kill."""
        leftovers = [p for p in self.parts.iterdir()] if self.parts.is_dir() else []
        if self.folder.is_dir():
            leftovers += [p for p in self.folder.glob(f".{OUTCOMES_FILE}.*")]
        for p in leftovers:
            if TEMP_MARK in p.name:
                p.unlink(missing_ok=True)


def stored_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics as they are stored: each float rounded to the nearest float32.

    Integers and floats beyond float32's range are kept as they are.
    """
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if isinstance(v, float) and not abs(v) > _FLOAT32_MAX:  # NaN passes
            v = float(np.float32(v))
        out[k] = v
    return out


def _float32_exact(values: Sequence[Any]) -> bool:
    return all(math.isnan(v) or float(np.float32(v)) == v for v in values)


def _table(records: Sequence[Mapping[str, Any]]):
    """A pyarrow table of records (``values`` are left out: they are in samples.csv)."""
    pa, _ = _pa()
    names: dict[str, None] = {}
    for r in records:
        if r.get("ok"):
            names.update(dict.fromkeys(r["metrics"]))
    columns: dict[str, Any] = {
        "index": pa.array([int(r["index"]) for r in records], pa.int64()),
        "ok": pa.array([bool(r.get("ok")) for r in records], pa.bool_()),
        "error": pa.array([None if r.get("ok") else str(r.get("error")) for r in records],
                          pa.string()),
    }  # fmt: skip
    for m in names:
        values = [r["metrics"].get(m) if r.get("ok") else None for r in records]
        present = [v for v in values if v is not None]
        is_int = present and all(isinstance(v, int) and not isinstance(v, bool) for v in present)
        if is_int:
            columns[m] = pa.array(values, pa.int64())
        else:
            values = [None if v is None else float(v) for v in values]
            exact = _float32_exact([v for v in values if v is not None])
            columns[m] = pa.array(values, pa.float32() if exact else pa.float64())
    return pa.table(columns)


def _atomic_parquet(
    table, path: Path, metadata: Mapping[bytes, bytes] | None, row_group: int | None = None
) -> None:
    """Write ``table`` to ``path`` as Parquet: temporary file, fsync, rename, fsync folder."""
    _, pq = _pa()
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    floats = [f.name for f in table.schema if str(f.type) in ("float", "double")]
    fd, tmp = temp_file(path, keep_suffix=True)
    try:
        with os.fdopen(fd, "wb") as fh:
            pq.write_table(
                table, fh, row_group_size=row_group or max(1, table.num_rows),
                use_byte_stream_split=floats or False, **_WRITE,
            )  # fmt: skip
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def read_jsonl(path: Path, n: int | None) -> tuple[dict[int, dict[str, Any]], int]:
    """Records of an ``outcomes.jsonl`` (versions up to 0.2) and its whole-record prefix."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}, 0
    good = data.rfind(b"\n") + 1
    records: dict[int, dict[str, Any]] = {}
    for lineno, line in enumerate(data[:good].split(b"\n"), start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            index = rec["index"]
        except (ValueError, KeyError, TypeError):
            raise DataError(
                f"{path}: line {lineno}: not a sweep record (expected JSON with an 'index')"
            ) from None
        if not isinstance(index, int) or index < 0 or (n is not None and index >= n):
            raise DataError(
                f"{path}: line {lineno}: index = {index!r}: expected a sample number "
                f"0..{'n-1' if n is None else n - 1}"
            )
        rec = {k: v for k, v in rec.items() if k != "values"}
        if rec.get("ok"):
            rec["metrics"] = {k: v for k, v in rec.get("metrics", {}).items() if v is not None}
        records.setdefault(index, rec)
    return records, good
