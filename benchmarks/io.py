"""I/O benchmark (issue 3): readers and the spectral library, each beside a plain peer in one process.

    .venv/bin/python benchmarks/io.py [--n 10000] [--points 1310] [--repeat 3]

1. read the 146 ramanchada2 files (ours: the dataset with metadata; peer: one ``pandas.read_csv`` per file);
2. read all 27 SPC files (ours; peer: spc-io's high-level ``SPC`` on the files it accepts);
3. import ``n`` spectra of ``points`` points into a new SQLite library (ours; peer: raw ``sqlite3``
   ``executemany`` of the same blobs and metadata rows, no hashing, no duplicate check);
4. query 1,000 of them back by metadata (``organ = colon AND class IN (...) AND laser = 785`` style;
   ours returns Spectrum objects; peer: one raw SQL join returning the blobs).
Goals: import >= 5,000 spectra/s, query of 1,000 <= 0.5 s. Best of ``repeat`` runs; ratio = ours / peer time.
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"


CPU: dict[str, float] = {}


def best(fn, repeat: int, key: str | None = None) -> tuple[float, object]:
    """Best wall time of ``repeat`` calls (and, under ``key``, the process CPU time of that call)."""
    times, result = [], None
    for _ in range(repeat):
        cpu = time.process_time()
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
        if key and times[-1] == min(times):
            CPU[key] = time.process_time() - cpu
    return min(times), result


def line(what: str, ours: float, peer: float, extra: str = "") -> None:
    print(f"{what:<44s} ours {ours:8.3f} s   peer {peer:8.3f} s   ratio {ours / peer:6.2f}  {extra}")


def bench_ramanchada2(repeat: int) -> None:
    from sensorbot.spectra.readers.ramanchada2 import Ramanchada2Dataset

    dataset = Ramanchada2Dataset(str(SHARED / "ramanchada2"))
    files = [SHARED / "ramanchada2" / f for f in dataset.table()["filename"]]

    def peer():
        out = []
        for f in files:
            text = f.read_text(errors="replace")
            if text.startswith("File Version;BW"):
                lines = text.splitlines()
                start = next(i for i, s in enumerate(lines) if s.startswith("Pixel;"))
                decimal = "," if "," in lines[start + 1] else "."
                frame = pd.read_csv(io.StringIO("\n".join(lines[start:])), sep=";", decimal=decimal)
                frame = frame[pd.to_numeric(frame["Raman Shift"], errors="coerce").notna()]
            else:
                frame = pd.read_csv(f, sep="\t", header=None)
            out.append(frame)
        return out

    ours_t, spectra = best(dataset.load_spectra, repeat)
    peer_t, _ = best(peer, repeat)
    line(
        "read 146 ramanchada2 files (+metadata)",
        ours_t,
        peer_t,
        f"{len(spectra)} spectra, {len(spectra) / ours_t:.0f} files/s",
    )


def bench_spc(repeat: int) -> None:
    from spc_io import SPC

    from sensorbot.spectra.readers.spc import SpcReader

    files = sorted(p for p in (SHARED / "spc").iterdir() if p.suffix.lower() == ".spc")
    reader = SpcReader()
    accepted = []
    for f in files:
        try:
            SPC.from_bytes_io(io.BytesIO(f.read_bytes()))
            accepted.append(f)
        except Exception:  # noqa: BLE001 - the peer refuses some files; they are left out of its timing
            continue
    ours_all, spectra = best(lambda: [s for f in files for s in reader.read(f)], repeat)
    ours_t, _ = best(lambda: [s for f in accepted for s in reader.read(f)], repeat)
    peer_t, _ = best(lambda: [SPC.from_bytes_io(io.BytesIO(f.read_bytes())) for f in accepted], repeat)
    line(f"read {len(accepted)} SPC files spc-io accepts", ours_t, peer_t)
    print(f"{'read all ' + str(len(files)) + ' SPC files (ours)':<44s} ours {ours_all:8.3f} s   {len(spectra)} spectra")


def synthetic(n: int, points: int):
    from sensorbot.spectra.model import Spectrum

    rng = np.random.default_rng(0)
    axis = np.linspace(100.0, 3200.0, points)
    X = rng.normal(size=(n, points))
    organs = np.array(["colon", "skin", "liver"])
    classes = np.array(["normal", "adenoma", "carcinoma", "hp", "other"])
    lasers = np.array([532, 785])
    rows = [
        {
            "label": str(classes[i % 5]),
            # i mod 60 fixes all three: 3/5 of labels x 1/3 organs x 1/2 lasers = 1,000 of 10,000 match
            "organ": str(organs[i % 3]),
            "laser": int(lasers[(i // 2) % 2]),
            "patient": f"P{i % 97}",
            "source": f"/lab/run{i // 100}/s{i}.txt",
            "name": f"s{i}",
        }
        for i in range(n)
    ]
    return axis, X, rows, [Spectrum(axis, X[i], rows[i]) for i in range(n)]


def peer_import(path: Path, axis: np.ndarray, X: np.ndarray, rows: list[dict]) -> None:
    con = sqlite3.connect(path)
    con.execute("PRAGMA page_size=32768")
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=NORMAL")
    con.execute("CREATE TABLE a (id INTEGER PRIMARY KEY, axis BLOB)")
    con.execute("CREATE TABLE s (id INTEGER PRIMARY KEY, axis_id INTEGER, y BLOB, meta TEXT)")
    con.execute("CREATE TABLE m (sid INTEGER, key TEXT, vt TEXT, vn REAL)")
    con.execute("CREATE INDEX m1 ON m (key, vt)")
    con.execute("CREATE INDEX m2 ON m (key, vn)")
    con.execute("INSERT INTO a VALUES (1, ?)", (axis.tobytes(),))
    con.executemany(
        "INSERT INTO s (id, axis_id, y, meta) VALUES (?, 1, ?, ?)",
        [(i + 1, X[i].tobytes(), json.dumps(r)) for i, r in enumerate(rows)],
    )
    con.executemany(
        "INSERT INTO m VALUES (?, ?, ?, ?)",
        [
            (i + 1, k, str(v), float(v) if isinstance(v, int) else None)
            for i, r in enumerate(rows)
            for k, v in r.items()
            if k not in ("source", "name", "label")
        ],
    )
    con.commit()
    con.close()


PEER_QUERY = """
SELECT s.y FROM s WHERE s.id IN (SELECT sid FROM m WHERE key = 'organ' AND vt = ?)
  AND s.id IN (SELECT sid FROM m WHERE key = 'laser' AND vn = ?)
  AND json_extract(s.meta, '$.label') IN (?, ?, ?) ORDER BY s.id
"""


def bench_library(n: int, points: int, repeat: int) -> None:
    from sensorbot.spectra.library import SpectralLibrary

    axis, X, rows, spectra = synthetic(n, points)
    where = {"organ": "colon", "label": ["normal", "adenoma", "carcinoma"], "laser": 785}
    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(10_000))

        def ours_import():
            library = SpectralLibrary(str(Path(tmp) / f"ours{next(counter)}.db"))
            library.import_spectra(spectra)
            return library

        def peer_import_once():
            peer_import(Path(tmp) / f"peer{next(counter)}.db", axis, X, rows)

        ours_t, library = best(ours_import, repeat, key="import")
        peer_t, _ = best(peer_import_once, repeat, key="peer_import")
        line(
            f"import {n} x {points} into SQLite",
            ours_t,
            peer_t,
            f"{n / ours_t:,.0f} spectra/s (goal >= 5,000); CPU ours {CPU['import']:.2f} s, "
            f"peer {CPU['peer_import']:.2f} s ({n / CPU['import']:,.0f} spectra per CPU second)",
        )

        ours_q, found = best(lambda: library.query(where), repeat)
        con = sqlite3.connect(Path(tmp) / "peer_q.db")
        con.close()
        peer_import(Path(tmp) / "peer_q.db", axis, X, rows)
        con = sqlite3.connect(Path(tmp) / "peer_q.db")
        peer_q, peer_rows = best(
            lambda: con.execute(PEER_QUERY, ("colon", 785, "normal", "adenoma", "carcinoma")).fetchall(), repeat
        )
        con.close()
        assert len(found) == len(peer_rows), (len(found), len(peer_rows))
        line(f"query {len(found)} spectra by metadata", ours_q, peer_q, "(goal <= 0.5 s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--points", type=int, default=1310)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    if SHARED.is_dir():
        bench_ramanchada2(args.repeat)
        bench_spc(args.repeat)
    else:
        print(f"shared data not found at {SHARED}: skipping the reader benchmarks")
    bench_library(args.n, args.points, args.repeat)


if __name__ == "__main__":
    main()
