"""Reading: track files (CSV, JSON of the ``traffic`` library, Parquet) → :class:`Fixes`, one row
per position report, in SI units, with every bad row reported by file, row and column.

A file is read as a table of columns (:func:`read_table`), its :class:`~rulec.tracks.formats.Layout`
is detected from the header and the options, and each quantity is converted column by column
(:func:`fixes_from_table`). A row without a readable id, time or position is dropped and counted
under its reason; an unreadable course, speed or altitude is taken as not available.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rulec.tracks.formats import FormatError, Layout, apply_options, detect

Float = NDArray[np.float64]
Int = NDArray[np.int64]
Str = NDArray[np.str_]
Cells = Sequence[Any] | NDArray[Any]
MAX_PRINTED = 10
"""Bad rows printed one by one; the others are counted."""


class TrackError(Exception):
    """A track file that cannot be read at all (missing, not a table, a column missing)."""


@dataclass(frozen=True)
class RowProblem:
    """One bad value: ``FILE:ROW:COL: warning[bad-row]: message``. ``row`` is the line in a CSV
    file (the header is line 1), the record number (from 1) in a JSON or Parquet file."""

    file: str
    row: int
    column: int  # 1-based position of the column in the header
    message: str
    dropped: bool  # the row was dropped (else the value was taken as not available)

    def __str__(self) -> str:
        return f"{self.file}:{self.row}:{self.column}: warning[bad-row]: {self.message}"


@dataclass
class ReadReport:
    """What reading left out: per reason, the rows dropped; per quantity, the values that were
    "not available"; the bad values themselves."""

    dropped: Counter[str] = field(default_factory=Counter)
    unavailable: Counter[str] = field(default_factory=Counter)
    problems: list[RowProblem] = field(default_factory=list)

    def merge(self, other: ReadReport) -> None:
        self.dropped.update(other.dropped)
        self.unavailable.update(other.unavailable)
        self.problems.extend(other.problems)


@dataclass(frozen=True)
class Table:
    """A file read as columns: name → values (strings from CSV, numbers or None from JSON,
    arrays from Parquet), and the row number of each record."""

    file: str
    header: tuple[str, ...]
    columns: Mapping[str, Cells]
    rows: Int  # (R,)
    seconds: frozenset[str] = frozenset()  # typed time columns, already in seconds


@dataclass(frozen=True)
class Fixes:
    """Position reports, one per row, SI units. ``pos`` is (lon, lat) in degrees if ``geographic``,
    else (x, y) in metres; ``course`` in degrees from north, clockwise; NaN: not available."""

    geographic: bool
    ids: Str  # (F,)
    t: Float  # (F,) seconds since the epoch (or the file's own origin)
    pos: Float  # (F, 2)
    course: Float  # (F,)
    speed: Float  # (F,) m/s
    alt: Float  # (F,) m
    file: Int  # (F,) index into ``files``
    row: Int  # (F,)
    files: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.t)

    def take(self, keep: NDArray[np.bool_] | Int) -> Fixes:
        """The rows selected by a mask or an index array."""
        return Fixes(
            self.geographic,
            self.ids[keep],
            self.t[keep],
            self.pos[keep],
            self.course[keep],
            self.speed[keep],
            self.alt[keep],
            self.file[keep],
            self.row[keep],
            self.files,
        )


def read_tracks(
    files: Sequence[str | Path],
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
) -> tuple[Fixes, ReadReport, list[Layout]]:
    """Track files → their fixes (concatenated: one id in two files is one vehicle), what was
    dropped, and the layout each file was read with. Raises TrackError for a file that cannot
    be read; all files must give positions the same way (lat/lon or x/y)."""
    parts, layouts, report = [], [], ReadReport()
    for index, file in enumerate(files):
        table = read_table(Path(file))
        try:
            layout = apply_options(detect(table.header), columns or {}, units or {}, table.header)
        except FormatError as err:
            raise TrackError(f"{file}: {err}") from None
        fixes, rep = fixes_from_table(table, layout, index)
        parts.append(fixes)
        layouts.append(layout)
        report.merge(rep)
    if len({f.geographic for f in parts}) > 1:
        raise TrackError("some files give latitude/longitude and others x/y; use one kind")
    return _concat(parts, tuple(str(f) for f in files)), report, layouts


def read_table(path: Path) -> Table:
    """A CSV, JSON (``.json``, ``.json.gz``: records or columns, as pandas writes them) or Parquet
    file → its Table. Raises TrackError if it is missing or not a table."""
    name = path.name.lower()
    try:
        if name.endswith(".parquet"):
            return _read_parquet(path)
        if name.endswith((".json", ".json.gz")):
            return _read_json(path)
        return _read_csv(path)
    except OSError as err:
        raise TrackError(f"{path}: {err.strerror or err}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, csv.Error, EOFError) as err:
        raise TrackError(f"{path}: not a readable table: {err}") from None


def _open_text(path: Path) -> io.TextIOBase:
    raw = path.read_bytes()
    data = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
    return io.StringIO(data.decode("utf-8-sig"))


def _read_csv(path: Path) -> Table:
    reader = csv.reader(_open_text(path))
    header = tuple(h.strip() for h in next(reader, []))
    if not header:
        raise TrackError(f"{path}: empty file; expected a header line with the column names")
    values: list[list[str]] = [[] for _ in header]
    rows = []
    for record in reader:
        if not record:
            continue
        record += [""] * (len(header) - len(record))
        for column, v in zip(values, record, strict=False):
            column.append(v.strip())
        rows.append(reader.line_num)
    return Table(
        str(path), header, dict(zip(header, values, strict=True)), np.asarray(rows, dtype=np.int64)
    )


def _read_json(path: Path) -> Table:
    data = json.load(_open_text(path))
    if isinstance(data, dict) and all(isinstance(v, dict) for v in data.values()):
        index = list(next(iter(data.values()), {}))  # pandas orient="columns": {col: {row: v}}
        columns = {c: [v.get(i) for i in index] for c, v in data.items()}
    elif isinstance(data, list) and all(isinstance(r, dict) for r in data):
        names = list(dict.fromkeys(k for r in data for k in r))  # orient="records"
        columns = {c: [r.get(c) for r in data] for c in names}
    else:
        raise TrackError(f"{path}: expected a list of records or an object of columns")
    n = len(next(iter(columns.values()), []))
    return Table(str(path), tuple(columns), columns, np.arange(1, n + 1, dtype=np.int64))


def _read_parquet(path: Path) -> Table:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise TrackError(
            f"{path}: reading Parquet needs pyarrow: pip install 'rulec[parquet]'"
        ) from None
    try:
        table = pq.read_table(path)
    except pa.ArrowException as err:
        raise TrackError(f"{path}: not a readable Parquet file: {err}") from None
    columns: dict[str, Cells] = {}
    times = []
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_timestamp(col.type):
            scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[col.type.unit]
            ticks = col.cast(pa.int64()).to_numpy(zero_copy_only=False)  # nulls: NaN
            columns[name] = np.asarray(ticks, dtype=np.float64) * scale
            times.append(name)
        else:
            columns[name] = col.to_pylist()
    n = table.num_rows
    rows = np.arange(1, n + 1, dtype=np.int64)
    return Table(str(path), tuple(table.column_names), columns, rows, frozenset(times))


def fixes_from_table(table: Table, layout: Layout, index: int) -> tuple[Fixes, ReadReport]:
    """A table and its layout → the fixes of its good rows and the report of the others."""
    report = ReadReport()
    n = len(table.rows)
    ok = np.ones(n, dtype=bool)
    values: dict[str, Float] = {}
    for q in ("t", "lat", "lon", "x", "y", "course", "speed", "alt"):
        if q in layout.columns:
            values[q] = _quantity(table, layout, q, ok, report)
    ids = _ids(table, layout, ok, report)
    pos = np.stack(
        [values["lon"], values["lat"]] if layout.geographic else [values["x"], values["y"]], axis=-1
    )
    nan = np.full(n, np.nan)
    fixes = Fixes(
        layout.geographic,
        ids,
        values["t"],
        pos,
        values.get("course", nan),
        values.get("speed", nan),
        values.get("alt", nan),
        np.full(n, index, dtype=np.int64),
        table.rows,
        (table.file,),
    )
    return fixes.take(ok), report


def _ids(table: Table, layout: Layout, ok: NDArray[np.bool_], report: ReadReport) -> Str:
    """The vehicle of each row: its id column as text, or the file's name if there is none."""
    if "id" not in layout.columns:
        return np.full(len(table.rows), Path(table.file).name.split(".")[0])
    raw = table.columns[layout.columns["id"]]
    ids = np.asarray(["" if v is None else str(v).strip() for v in raw], dtype=np.str_)
    flag = _Flagger(table, layout.columns["id"], "id", True, ok, report)
    flag(ids == "", f"{layout.columns['id']} is empty", "empty")
    return ids


def _quantity(
    table: Table, layout: Layout, q: str, ok: NDArray[np.bool_], report: ReadReport
) -> Float:
    """One quantity's column → its values in SI; bad rows flagged (and cleared from ``ok`` for the
    required quantities, set to NaN for the others)."""
    name = layout.columns[q]
    raw = table.columns[name]
    required = q in ("t", "lat", "lon", "x", "y")
    flag = _Flagger(table, name, q, required, ok, report)
    values, bad = _times(raw, layout) if q == "t" else _numbers(raw)
    flag(bad, f"{name} is not a {'time' if q == 't' else 'number'}", "not readable")
    if q != "t":
        values = _not_available(values, layout, q, report)
    if required:
        flag(np.isnan(values) & ~bad, f"{name} is empty", "empty", printed=False)
    out_of_range = _out_of_range(values, q)
    flag(out_of_range, f"{name} is out of range", "out of range")
    values[bad | out_of_range] = np.nan
    if q == "t" and name in table.seconds:
        return values
    return values * (layout.scale(q) if q in ("t", "x", "y", "speed", "alt") else 1.0)


def _not_available(values: Float, layout: Layout, q: str, report: ReadReport) -> Float:
    """The layout's "not available" codes → NaN (counted); AIS's signed course unwrapped."""
    codes = layout.missing.get(q, ())
    if q == "course" and layout.signed_cog:
        values = np.where(values < 0, values + 409.6, values)
        codes = tuple(c + 409.6 if c < 0 else c for c in codes)
    na = np.isin(np.round(values, 6), np.round(codes, 6)) if codes else np.zeros(len(values), bool)
    report.unavailable[q] += int(np.count_nonzero(na))
    return np.where(na, np.nan, values)


RANGES = {
    "lat": (-90.0, 90.0),
    "lon": (-180.0, 180.0),
    "course": (-360.0, 360.0),
    "speed": (0.0, math.inf),
}


def _out_of_range(values: Float, q: str) -> NDArray[np.bool_]:
    lo, hi = RANGES.get(q, (-math.inf, math.inf))
    with np.errstate(invalid="ignore"):
        return np.isinf(values) | (values < lo) | (values > hi)


@dataclass(frozen=True)
class _Flagger:
    """Records the bad rows of one column: a RowProblem each (the first MAX_PRINTED of each kind),
    a count per reason, and the row dropped if the quantity is required."""

    table: Table
    name: str
    quantity: str
    required: bool
    ok: NDArray[np.bool_]
    report: ReadReport

    def __call__(
        self, bad: NDArray[np.bool_], message: str, reason: str, printed: bool = True
    ) -> None:
        where = np.flatnonzero(bad & self.ok)
        if not len(where):
            return
        if self.required:
            self.report.dropped[f"{self.quantity} {reason}"] += len(where)
            self.ok[where] = False
        else:
            self.report.unavailable[f"{self.quantity} {reason}"] += len(where)
        if not printed:
            return
        column = self.table.header.index(self.name) + 1
        raw = self.table.columns[self.name]
        tail = "; row dropped" if self.required else "; taken as not available"
        for i in where[:MAX_PRINTED]:
            self.report.problems.append(
                RowProblem(self.table.file, int(self.table.rows[i]), column,
                           f"{message}: {raw[int(i)]!r}{tail}", self.required)
            )  # fmt: skip


def _numbers(raw: Cells) -> tuple[Float, NDArray[np.bool_]]:
    """Cells → floats and where a cell is not a number; empty cells and None are NaN, not bad."""
    if isinstance(raw, np.ndarray) and raw.dtype.kind == "f":
        return raw.astype(np.float64), np.zeros(len(raw), dtype=bool)
    try:
        values = np.asarray([np.nan if v is None or v == "" else v for v in raw], dtype=np.float64)
        return values, np.zeros(len(values), dtype=bool)
    except (ValueError, TypeError):
        pass
    parsed = [_number(v) for v in raw]
    values = np.asarray([math.nan if p is None else p for p in parsed], dtype=np.float64)
    return values, np.asarray([p is None for p in parsed], dtype=bool)


def _number(v: Any) -> float | None:
    """A cell → a float, NaN if empty, None if it is not a number."""
    if v is None or v == "":
        return math.nan
    if isinstance(v, bool):
        return None
    try:
        return float(v)
    except (ValueError, TypeError):
        return None


def _times(raw: Cells, layout: Layout) -> tuple[Float, NDArray[np.bool_]]:
    """Time cells → seconds since the epoch in the layout's time unit (numbers), or ISO 8601 text
    (a time without a zone is UTC), converted so that ``scale("t")`` gives seconds."""
    numbers, bad = _numbers(raw)
    if not bad.any():
        return numbers, bad
    cache: dict[str, float | None] = {}  # AIS files repeat each second many times
    unit = layout.scale("t")
    out = numbers.copy()
    for i in np.flatnonzero(bad).tolist():
        v = raw[i]
        if isinstance(v, str) and v not in cache:
            cache[v] = _iso(v)
        parsed = cache.get(v) if isinstance(v, str) else None
        out[i] = math.nan if parsed is None else parsed / unit
    return out, bad & np.isnan(out)


def _iso(text: str) -> float | None:
    """ISO 8601 text → seconds since the epoch, or None."""
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        return None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return moment.timestamp()


def _concat(parts: Sequence[Fixes], files: tuple[str, ...]) -> Fixes:
    if not parts:
        raise TrackError("no track files given")
    cat = np.concatenate
    return Fixes(
        parts[0].geographic,
        cat([p.ids for p in parts]),
        cat([p.t for p in parts]),
        cat([p.pos for p in parts]),
        cat([p.course for p in parts]),
        cat([p.speed for p in parts]),
        cat([p.alt for p in parts]),
        cat([p.file for p in parts]),
        cat([p.row for p in parts]),
        files,
    )
