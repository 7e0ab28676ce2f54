"""The spectral library database (seed §3.5.2.1), on SQLAlchemy Core: SQLite by default, any URL otherwise.

Tables: ``axes`` (each distinct wavenumber axis once, float64 bytes), ``spectra`` (intensities as
float64 bytes, label, source, name, a content hash, the full metadata as JSON) and ``spectrum_metadata``
(one row per metadata field: text value, and numeric value where the value is a number) that the
metadata queries run on. All values reach the database as bound parameters, never as SQL text.

Imports run in one transaction: all spectra of an import are stored or none is. A spectrum whose
content hash (SHA-256 of its axis and intensities) is already stored, or repeated in the same import,
is a duplicate: skipped and reported (``on_duplicate="skip"``) or an error (``"error"``).

Writers serialise: an import takes the database's write lock *before* its duplicate check (SQLite
``BEGIN IMMEDIATE``; PostgreSQL a transaction-scoped advisory lock that readers do not wait for), so
processes importing overlapping folders at once end with the union, each spectrum and axis stored
once, and no batch refused for a row another import added meanwhile. Readers are never blocked.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import (
    JSON,
    Column,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Table,
    Text,
    and_,
    create_engine,
    event,
    func,
    select,
)
from sqlalchemy.engine import Engine

from sensorbot.spectra.model import SpectralSet, Spectrum

log = logging.getLogger(__name__)

DEFAULT_URL = "runs/library.db"
COLUMN_KEYS = ("label", "source", "name")
OPERATORS = {"==", "!=", "<", "<=", ">", ">=", "in", "not in", "like"}
CHUNK = 500
# Text values are indexed; B-tree entries have size limits (PostgreSQL ~2.7 kB), so the queryable copy of
# a long value is cut here. The full value stays in the spectrum's JSON metadata.
MAX_INDEXED_TEXT = 1000

metadata_obj = MetaData()

axes = Table(
    "axes",
    metadata_obj,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("axis_hash", String(64), nullable=False, unique=True),
    Column("n_points", Integer, nullable=False),
    Column("wavenumbers", LargeBinary, nullable=False),
)

spectra = Table(
    "spectra",
    metadata_obj,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("content_hash", String(64), nullable=False, unique=True),
    Column("axis_id", Integer, ForeignKey("axes.id"), nullable=False),
    Column("label", Text, nullable=False, default=""),
    Column("source", Text, nullable=False, default=""),
    Column("name", Text, nullable=False, default=""),
    Column("wn_min", Float, nullable=False),
    Column("wn_max", Float, nullable=False),
    Column("intensities", LargeBinary, nullable=False),
    Column("meta", JSON, nullable=False),
    Index("ix_spectra_label", "label"),
    Index("ix_spectra_source", "source"),
)

spectrum_metadata = Table(
    "spectrum_metadata",
    metadata_obj,
    Column("spectrum_id", Integer, ForeignKey("spectra.id", ondelete="CASCADE"), nullable=False),
    Column("key", String(200), nullable=False),
    Column("value_text", Text, nullable=True),
    Column("value_num", Float, nullable=True),
    Index("ix_metadata_key_text", "key", "value_text"),
    Index("ix_metadata_key_num", "key", "value_num"),
)


class LibraryError(ValueError):
    """A library operation that cannot be done (bad query, duplicate, invalid spectrum); nothing was written."""


@dataclass
class ImportReport:
    """Outcome of one import: indices (into the input) of stored spectra and of duplicates."""

    n_input: int
    imported: list[int] = field(default_factory=list)
    duplicates: list[int] = field(default_factory=list)
    ids: list[int] = field(default_factory=list)

    @property
    def n_imported(self) -> int:
        return len(self.imported)


def resolve_url(url: str | None) -> str:
    """A SQLAlchemy URL; a plain path (or None: ``runs/library.db``) becomes SQLite, relative to the repo root."""
    from sensorbot.paths import repo_root

    url = url or DEFAULT_URL
    if "://" in url:
        return url
    path = Path(url).expanduser()
    if not path.is_absolute():
        path = (repo_root() or Path.cwd()) / path
    path.parent.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{path}"


WRITE_OPTION = "sensorbot_write"
POSTGRES_WRITE_LOCK = 0x5E5B07  # advisory lock key of the library's writers
SQLITE_BUSY_TIMEOUT_MS = 120_000  # concurrent importers queue for the write lock rather than fail


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    # pysqlite would open transactions lazily (after our reads); SQLAlchemy's "begin" event does it instead
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    # Large pages suit the ~10 kB intensity blobs (fewer overflow pages); takes effect on a new file only.
    cursor.execute("PRAGMA page_size=32768")
    cursor.execute("PRAGMA cache_size=-65536")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def _sqlite_begin(conn: Any) -> None:
    """A write transaction takes SQLite's write lock at once, so its duplicate check sees every committed row."""
    conn.exec_driver_sql("BEGIN IMMEDIATE" if conn.get_execution_options().get(WRITE_OPTION) else "BEGIN")


def axis_hash(wavenumbers: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(wavenumbers, dtype="<f8").tobytes()).hexdigest()


def content_hash(wavenumbers: np.ndarray, intensities: np.ndarray, axis_digest: str | None = None) -> str:
    """SHA-256 over the axis digest and the float64 intensities: identical spectra, identical hash."""
    h = hashlib.sha256((axis_digest or axis_hash(wavenumbers)).encode())
    h.update(np.ascontiguousarray(intensities, dtype="<f8").data)
    return h.hexdigest()


def _plain(value: Any) -> Any:
    """JSON-safe metadata value (numpy scalars to Python, NaN to None)."""
    if type(value) is str or type(value) is int:  # the common case, checked first for bulk imports
        return value
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, str | int | float | bool):
        return value
    if isinstance(value, Path | pd.Timestamp):
        return str(value)
    if value is pd.NA or value is pd.NaT:
        return None
    raise LibraryError(f"metadata value {value!r} of type {type(value).__name__} cannot be stored")


_NUMBER = re.compile(r"^\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$")


def _numeric(value: Any) -> float | None:
    """The value as a number for numeric queries (numbers and numeric strings), else None."""
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int | float):
        return float(value) if math.isfinite(value) else None
    if not _NUMBER.match(str(value)):
        return None
    try:
        number = float(str(value).strip())
    except ValueError:
        return None
    return number if math.isfinite(number) else None


def _bulk_insert(conn: Any, table: Table, columns: Sequence[str], rows: list[tuple[Any, ...]]) -> None:
    """Insert many rows: SQLite straight through the driver's executemany (SQLAlchemy's per-row parameter
    processing would cost more than the writes), other databases through Core's batched insert.

    Table and column names are this module's constants; all values are bound parameters.
    """
    if not rows:
        return
    if conn.dialect.name == "sqlite":
        json_cols = [i for i, c in enumerate(columns) if isinstance(table.c[c].type, JSON)]
        if json_cols:
            rows = [tuple(json.dumps(v) if i in json_cols else v for i, v in enumerate(r)) for r in rows]
        placeholders = ", ".join("?" for _ in columns)
        conn.exec_driver_sql(f"INSERT INTO {table.name} ({', '.join(columns)}) VALUES ({placeholders})", rows)
    else:
        conn.execute(table.insert(), [dict(zip(columns, r, strict=True)) for r in rows])


SPECTRA_COLUMNS = ("content_hash", "axis_id", "label", "source", "name", "wn_min", "wn_max", "intensities", "meta")
METADATA_COLUMNS = ("spectrum_id", "key", "value_text", "value_num")


class SpectralLibrary:
    """A spectral library at a SQLAlchemy URL (or SQLite file path; default ``runs/library.db``)."""

    def __init__(self, url: str | None = None, engine: Engine | None = None) -> None:
        self.url = resolve_url(url)
        self.engine = engine or create_engine(self.url)
        if self.engine.dialect.name == "sqlite":
            event.listen(self.engine, "connect", _sqlite_pragmas)
            event.listen(self.engine, "begin", _sqlite_begin)
        with self._writing() as conn:
            metadata_obj.create_all(conn)

    @contextlib.contextmanager
    def _writing(self) -> Iterator[Any]:
        """A transaction holding the library's write lock from its first statement (see the module docstring)."""
        with self.engine.connect() as conn, conn.execution_options(**{WRITE_OPTION: True}).begin():
            if conn.dialect.name == "postgresql":
                # one lock for every sensorbot writer of this database, released at commit; readers never wait
                conn.exec_driver_sql(f"SELECT pg_advisory_xact_lock({POSTGRES_WRITE_LOCK})")
            yield conn

    def count(self) -> int:
        with self.engine.connect() as conn:
            return int(conn.execute(select(func.count()).select_from(spectra)).scalar_one())

    def import_spectra(
        self, items: Sequence[Spectrum], on_duplicate: str = "skip", batch_note: str | None = None
    ) -> ImportReport:
        """Store spectra (each with its own axis) in one transaction; duplicates by content hash."""
        if on_duplicate not in ("skip", "error"):
            raise LibraryError(f"on_duplicate must be 'skip' or 'error', got {on_duplicate!r}")
        prepared = []
        # Spectra of one set share one axis array: hash it once (keyed by the array object, kept alive).
        axis_digests: dict[int, tuple[np.ndarray, str]] = {}
        for i, s in enumerate(items):
            if not np.all(np.isfinite(s.intensities)):
                raise LibraryError(f"spectrum {i} ({s.name}): intensities contain NaN or inf; nothing imported")
            meta = {str(k): _plain(v) for k, v in s.metadata.items()}
            if batch_note is not None:
                meta.setdefault("import_note", batch_note)
            key = id(s.wavenumbers)
            if key not in axis_digests:
                axis_digests[key] = (s.wavenumbers, axis_hash(s.wavenumbers))
            digest = axis_digests[key][1]
            prepared.append((s, meta, content_hash(s.wavenumbers, s.intensities, digest), digest))
        report = ImportReport(n_input=len(prepared))
        with self._writing() as conn:
            hashes = [h for _, _, h, _ in prepared]
            existing = set()
            for k in range(0, len(hashes), CHUNK):
                chunk = hashes[k : k + CHUNK]
                existing.update(
                    conn.execute(select(spectra.c.content_hash).where(spectra.c.content_hash.in_(chunk))).scalars()
                )
            seen: set[str] = set()
            keep = []
            for i, (_, _, h, _) in enumerate(prepared):
                if h in existing or h in seen:
                    report.duplicates.append(i)
                else:
                    seen.add(h)
                    keep.append(i)
            if report.duplicates and on_duplicate == "error":
                raise LibraryError(
                    f"{len(report.duplicates)} duplicate spectra (inputs {report.duplicates[:10]}); nothing imported"
                )
            axis_ids = self._axis_ids(conn, [prepared[i][0].wavenumbers for i in keep], [prepared[i][3] for i in keep])
            rows = []
            for i, axis_id in zip(keep, axis_ids, strict=True):
                s, meta, h, _ = prepared[i]
                rows.append(
                    (
                        h,
                        axis_id,
                        str(meta.get("label") or ""),
                        str(meta.get("source") or ""),
                        str(meta.get("name") or ""),
                        float(s.wavenumbers[0]),
                        float(s.wavenumbers[-1]),
                        np.ascontiguousarray(s.intensities, dtype="<f8").tobytes(),
                        meta,
                    )
                )
            _bulk_insert(conn, spectra, SPECTRA_COLUMNS, rows)
            id_of: dict[str, int] = {}
            for k in range(0, len(rows), CHUNK):
                chunk = [r[0] for r in rows[k : k + CHUNK]]
                id_of.update(
                    conn.execute(
                        select(spectra.c.content_hash, spectra.c.id).where(spectra.c.content_hash.in_(chunk))
                    ).all()
                )
            report.ids = [id_of[r[0]] for r in rows]
            numbers: dict[Any, float | None] = {}
            meta_rows = []
            for sid, r in zip(report.ids, rows, strict=True):
                for key, v in r[-1].items():
                    if key in COLUMN_KEYS:  # stored (and queried) as columns of `spectra`
                        continue
                    # the same few values repeat across thousands of spectra: parse each once
                    cache_key = (type(v), v)
                    if cache_key not in numbers:
                        numbers[cache_key] = _numeric(v)
                    text = None if v is None else str(v)[:MAX_INDEXED_TEXT]
                    meta_rows.append((sid, key, text, numbers[cache_key]))
            self._insert_metadata(conn, meta_rows)
            report.imported = keep
        log.info("library %s: imported %d, %d duplicates", self.url, report.n_imported, len(report.duplicates))
        return report

    def _insert_metadata(self, conn: Any, rows: list[tuple[Any, ...]]) -> None:
        _bulk_insert(conn, spectrum_metadata, METADATA_COLUMNS, rows)

    def _axis_ids(self, conn: Any, axis_list: list[np.ndarray], keys: list[str]) -> list[int]:
        """The id of every axis (``keys``: their digests), inserting new ones; identical axes share one row."""
        unique = dict(zip(keys, axis_list, strict=True))
        ids = {}
        names = list(unique)
        for k in range(0, len(names), CHUNK):
            chunk = names[k : k + CHUNK]
            ids.update(conn.execute(select(axes.c.axis_hash, axes.c.id).where(axes.c.axis_hash.in_(chunk))).all())
        new = [
            {"axis_hash": h, "n_points": int(unique[h].size), "wavenumbers": unique[h].astype("<f8").tobytes()}
            for h in names
            if h not in ids
        ]
        if new:
            conn.execute(axes.insert(), new)
            for k in range(0, len(new), CHUNK):
                chunk = [r["axis_hash"] for r in new[k : k + CHUNK]]
                ids.update(conn.execute(select(axes.c.axis_hash, axes.c.id).where(axes.c.axis_hash.in_(chunk))).all())
        return [ids[k] for k in keys]

    def import_set(self, data: SpectralSet, **kwargs: Any) -> ImportReport:
        """Store every spectrum of a set (its labels and metadata rows) in one transaction."""
        return self.import_spectra(data.spectra(), **kwargs)

    def import_files(
        self, paths: Iterable[str], pattern: str = "*", reader: str = "auto", **kwargs: Any
    ) -> ImportReport:
        """Read files/folders (groups from subfolders, as the ``files`` dataset) and store them."""
        from sensorbot.spectra.readers.files import FilesDataset

        return self.import_spectra(
            FilesDataset(paths=list(paths), pattern=pattern, reader=reader).load_spectra(), **kwargs
        )

    # -- queries --------------------------------------------------------------------------------

    def _condition(self, key: str, spec: Any) -> Any:
        """One ``key: spec`` condition as a SQL expression with bound parameters."""
        if isinstance(spec, Mapping):
            parts = [self._comparison(key, op, value) for op, value in spec.items()]
            return and_(*parts)
        if isinstance(spec, list | tuple | set):
            return self._comparison(key, "in", list(spec))
        return self._comparison(key, "==", spec)

    def _comparison(self, key: str, op: str, value: Any) -> Any:
        if op not in OPERATORS:
            raise LibraryError(f"query on {key!r}: unknown operator {op!r}; use one of {sorted(OPERATORS)}")
        values = list(value) if op in ("in", "not in") else [value]
        if op in ("in", "not in") and not values:
            raise LibraryError(f"query on {key!r}: empty list for {op!r}")
        numeric = (
            key not in COLUMN_KEYS
            and op != "like"
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        )
        if op in ("<", "<=", ">", ">=") and not numeric:
            raise LibraryError(f"query on {key!r}: {op} needs a number, got {value!r}")
        if key in COLUMN_KEYS:
            column = spectra.c[key]
        else:
            column = spectrum_metadata.c.value_num if numeric else spectrum_metadata.c.value_text
        params = [float(v) for v in values] if numeric else [str(v) for v in values]
        expr = {
            "==": lambda: column == params[0],
            "!=": lambda: column != params[0],
            "<": lambda: column < params[0],
            "<=": lambda: column <= params[0],
            ">": lambda: column > params[0],
            ">=": lambda: column >= params[0],
            "in": lambda: column.in_(params),
            "not in": lambda: column.not_in(params),
            "like": lambda: column.like(str(value)),
        }[op]()
        if key in COLUMN_KEYS:
            return expr
        sub = select(spectrum_metadata.c.spectrum_id).where(spectrum_metadata.c.key == key, expr)
        return spectra.c.id.in_(sub)

    def query_ids(self, where: Mapping[str, Any] | None = None, limit: int | None = None) -> list[int]:
        """Ids of spectra matching every condition: ``{key: value | [values] | {op: value}}``."""
        stmt = select(spectra.c.id).order_by(spectra.c.id)
        conditions = [self._condition(str(k), v) for k, v in (where or {}).items()]
        if conditions:
            stmt = stmt.where(and_(*conditions))
        if limit is not None:
            stmt = stmt.limit(int(limit))
        with self.engine.connect() as conn:
            return list(conn.execute(stmt).scalars())

    def fetch(self, ids: Sequence[int]) -> list[Spectrum]:
        """The spectra with these ids, in that order, with their own axes and metadata."""
        out: dict[int, Spectrum] = {}
        axis_cache: dict[int, np.ndarray] = {}
        with self.engine.connect() as conn:
            for k in range(0, len(ids), CHUNK):
                chunk = list(ids[k : k + CHUNK])
                rows = conn.execute(
                    select(spectra.c.id, spectra.c.axis_id, spectra.c.intensities, spectra.c.meta).where(
                        spectra.c.id.in_(chunk)
                    )
                ).all()
                missing = {r.axis_id for r in rows} - set(axis_cache)
                if missing:
                    for a in conn.execute(select(axes.c.id, axes.c.wavenumbers).where(axes.c.id.in_(missing))):
                        axis_cache[a.id] = np.frombuffer(a.wavenumbers, dtype="<f8")
                for r in rows:
                    meta = r.meta if isinstance(r.meta, dict) else json.loads(r.meta)
                    out[r.id] = Spectrum(
                        axis_cache[r.axis_id], np.frombuffer(r.intensities, dtype="<f8"), {**meta, "library_id": r.id}
                    )
        return [out[i] for i in ids]

    def query(self, where: Mapping[str, Any] | None = None, limit: int | None = None) -> list[Spectrum]:
        return self.fetch(self.query_ids(where, limit))

    def query_set(
        self, where: Mapping[str, Any] | None = None, resample: dict[str, Any] | None = None, limit: int | None = None
    ) -> SpectralSet:
        """Matching spectra as a set (``resample`` when their axes differ)."""
        from sensorbot.spectra.readers.base import spectra_to_set

        found = self.query(where, limit)
        if not found:
            raise LibraryError(f"no spectrum in {self.url} matches {dict(where or {})}")
        return spectra_to_set(found, resample, what=f"library query {dict(where or {})}")

    def query_group(
        self, name: str, where: Mapping[str, Any] | None = None, notes: str = "", copy_to: str | Path | None = None
    ) -> Any:
        """Matching spectra as a :class:`~sensorbot.spectra.groups.Group`.

        Without ``copy_to`` the group lists the spectra's source files; with it, the spectra are first
        copied to that local folder as two-column text files (as the seed's database access does) and
        the group lists the copies.
        """
        from sensorbot.spectra.export import write_spectrum_files
        from sensorbot.spectra.groups import Group

        found = self.query(where)
        notes = notes or f"library query {dict(where or {})} on {self.url}"
        if copy_to is not None:
            return Group(name, [str(p) for p in write_spectrum_files(found, copy_to)], notes=notes)
        files = [s.metadata.get("source") for s in found]
        return Group(name, [f for f in files if f], notes=notes)

    def metadata_table(self) -> pd.DataFrame:
        """Every stored spectrum's id, label, source, name and range (for browsing)."""
        with self.engine.connect() as conn:
            rows = conn.execute(
                select(
                    spectra.c.id, spectra.c.label, spectra.c.source, spectra.c.name, spectra.c.wn_min, spectra.c.wn_max
                )
            ).all()
        return pd.DataFrame(rows, columns=["id", "label", "source", "name", "wn_min", "wn_max"])
