"""Leak check: spectra that appear on both sides of a train/test split.

A test spectrum identical to a training spectrum (same content hash of its float64 intensities) or
nearly so (relative distance ``‖a − b‖ / max(‖a‖, ‖b‖)`` below ``tolerance``) is not an independent
test: the classifier has seen it. RaMPP holds two such copies (sea-water ``PS V1`` is fresh-water
``PS V3`` byte for byte, sea-water ``PA V1`` is fresh-water ``PA V2``), so its default task, train fresh
water + references and test sea water, tests two training spectra. Every evaluation reports its leaks
(``leaks.tsv``, metrics ``n_identical_pairs``, ``n_near_identical_pairs``, ``n_leaked_test_spectra``).
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.distance import cdist

from sensorbot.spectra.model import SpectralSet

log = logging.getLogger(__name__)

# RaMPP's closest distinct measurements are 4 % apart; copies are 0 % apart.
DEFAULT_TOLERANCE = 0.01


def row_hashes(X: np.ndarray) -> np.ndarray:
    """SHA-256 (16 hex digits) of every row's float64 bytes; hashlib has no batched form, rows are few."""
    rows = np.ascontiguousarray(np.asarray(X, dtype=np.float64))
    return np.array([hashlib.sha256(row.tobytes()).hexdigest()[:16] for row in rows])


def spectrum_ids(data: SpectralSet) -> list[str]:
    """Readable ids: ``<source file>:<name>`` where the metadata has them, else ``spectrum <i>``."""
    meta = data.metadata.reset_index(drop=True)
    ids = []
    for i in range(len(data)):
        parts = [Path(str(meta.at[i, "source"])).name] if "source" in meta.columns else []
        if "name" in meta.columns:
            parts.append(str(meta.at[i, "name"]))
        ids.append(":".join(parts) if parts else f"spectrum {i}")
    return ids


@dataclass(frozen=True)
class LeakReport:
    """Train/test pairs that are copies: ``pairs`` has train and test index and id, kind, distance."""

    pairs: pd.DataFrame
    tolerance: float

    @property
    def n_identical(self) -> int:
        return int((self.pairs["kind"] == "identical").sum())

    @property
    def n_near_identical(self) -> int:
        return int((self.pairs["kind"] == "near-identical").sum())

    @property
    def leaked_test(self) -> np.ndarray:
        """Indices of test spectra with a copy among their fold's training spectra."""
        return np.unique(self.pairs["test_index"].to_numpy(dtype=int))

    def metrics(self) -> dict[str, float]:
        return {
            "n_identical_pairs": float(self.n_identical),
            "n_near_identical_pairs": float(self.n_near_identical),
            "n_leaked_test_spectra": float(self.leaked_test.size),
        }

    def describe(self) -> str:
        if self.pairs.empty:
            return "no test spectrum is a copy of a training spectrum"
        listed = "; ".join(
            f"{r.test_id} = {r.train_id} ({r.kind})" for r in self.pairs.drop_duplicates("test_index").itertuples()
        )
        return (
            f"{self.leaked_test.size} test spectra are copies of training spectra "
            f"({self.n_identical} identical, {self.n_near_identical} near-identical pairs): {listed}"
        )


def find_leaks(
    X: np.ndarray,
    splits: Sequence[tuple[np.ndarray, np.ndarray]],
    ids: Sequence[str],
    tolerance: float = DEFAULT_TOLERANCE,
) -> LeakReport:
    """Pairs (train, test) of the same split whose spectra ``X[i]`` are identical or within ``tolerance``.

    ``splits`` are ``(train indices, test indices)`` per fold; a pair found in several folds (e.g.
    leave-one-out) is listed once.
    """
    X = np.asarray(X, dtype=float)
    if tolerance < 0:
        raise ValueError(f"leak check: tolerance must be ≥ 0, got {tolerance}")
    hashes = row_hashes(X)
    norms = np.linalg.norm(X, axis=1)
    distance = cdist(X, X) / np.maximum(np.maximum.outer(norms, norms), np.finfo(float).tiny)
    close = (distance <= tolerance) | (hashes[:, None] == hashes[None, :])
    np.fill_diagonal(close, False)
    rows = {}
    for train, test in splits:
        sub = close[np.ix_(train, test)]
        for a, b in zip(*np.nonzero(sub), strict=True):
            i, j = int(train[a]), int(test[b])
            kind = "identical" if hashes[i] == hashes[j] else "near-identical"
            rows[(i, j)] = (i, j, ids[i], ids[j], kind, float(distance[i, j]), hashes[j])
    columns = ["train_index", "test_index", "train_id", "test_id", "kind", "relative_distance", "content_hash"]
    pairs = pd.DataFrame(sorted(rows.values()), columns=columns)
    return LeakReport(pairs, tolerance)
