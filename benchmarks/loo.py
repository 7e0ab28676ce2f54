"""Leave-one-out speed in the seed's Table 3.1 setting: 93 spectra × 1,310 points, three groups, PCA 95 %.

Runs sensorbot's leave-one-out (Gram-matrix fold PCA, batched MLP) and, in the same process, the
straightforward peers: scikit-learn's ``cross_val_predict(Pipeline(PCA(0.95), LDA | SVC), cv=LeaveOneOut())``
and, for the MLP, a per-fold loop (a fresh PCA and the same network trained for the same epochs per
fold). Prints wall times, the seed's times (Pentium D, 2013: LDA 7.5 s, ANN 85.8 s, SVM 134.7 s)
and the ratios. Synthetic spectra: 12 Gaussian bands with group-dependent weights plus noise; the
groups overlap (LDA about 0.9 accurate, like the seed's Table 3.2) and PCA at 95 % keeps about as
many components as the seed's seven. Not a test; nothing is asserted.

    .venv/bin/python benchmarks/loo.py [--repeats 3] [--skip-loop]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.decomposition import PCA
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.model_selection import LeaveOneOut, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.svm import SVC
from threadpoolctl import threadpool_limits

from sensorbot.registry import CLASSIFIER, build
from sensorbot.spectra.evaluation.engine import cross_validate
from sensorbot.spectra.evaluation.folds import LeaveOneOutEvaluator
from sensorbot.spectra.features.pca import PCAFeatures
from sensorbot.spectra.model import SpectralSet

SEED_SECONDS = {"lda": 7.5, "mlp": 85.8, "svm": 134.7}


def seed_like_spectra(seed: int = 0) -> SpectralSet:
    """93 spectra (groups of 30, 31, 32) × 1,310 points on 600–1800 cm⁻¹."""
    rng = np.random.default_rng(seed)
    axis = np.linspace(600.0, 1800.0, 1310)
    bands = np.exp(-(((axis[None, :] - rng.uniform(650, 1750, (12, 1))) / 10.0) ** 2))
    labels = np.repeat(np.array(["A", "B", "C"]), [30, 31, 32])
    means = rng.normal(0, 1, (3, 12))
    weights = means[np.searchsorted(["A", "B", "C"], labels)] + rng.normal(0, 1.0, (93, 12))
    X = weights @ bands + rng.normal(0, 0.02, (93, 1310))
    return SpectralSet(axis, X, labels)


def best_of(repeats: int, call) -> tuple[float, object]:  # noqa: ANN001 - any callable
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-loop", action="store_true", help="skip the slow per-fold MLP loop")
    args = parser.parse_args()
    data = seed_like_spectra()
    X, y = data.intensities, data.labels
    folds = LeaveOneOutEvaluator().folds(data)
    import torch  # noqa: F401 - imported before timing: import time is not leave-one-out time

    small = data.subset(np.arange(0, 93, 5))  # warm-up: first calls load code paths
    for warm in ("lda", "svm", {"name": "mlp", "epochs": 2}):
        cross_validate(
            small.intensities, small.labels, LeaveOneOutEvaluator().folds(small), PCAFeatures(), build(CLASSIFIER, warm)
        )
    print(f"data: {X.shape[0]} spectra x {X.shape[1]} points, 3 groups, leave-one-out ({len(folds)} folds)")
    peers = {"lda": LinearDiscriminantAnalysis(), "svm": SVC()}
    for name in ("lda", "svm", "mlp"):
        classifier = build(CLASSIFIER, name)
        ours_s, result = best_of(args.repeats, lambda c=classifier: cross_validate(X, y, folds, PCAFeatures(), c))
        accuracy = float(np.mean(result.predicted == y))
        line = (
            f"{name}: sensorbot LOO {ours_s:.3f} s (accuracy {accuracy:.3f}, PCA components per fold "
            f"{int(result.n_features.min())}-{int(result.n_features.max())}); seed {SEED_SECONDS[name]} s "
            f"-> {SEED_SECONDS[name] / ours_s:.0f}x"
        )
        if name in peers:
            pipe = make_pipeline(PCA(0.95, svd_solver="full"), peers[name])
            # one BLAS thread for the peer too (sensorbot's folds run single-threaded): on a shared 2-core
            # machine threaded BLAS slows the small per-fold SVDs down severalfold and would flatter the ratio
            with threadpool_limits(1):
                peer_s, peer = best_of(1, lambda p=pipe: cross_val_predict(p, X, y, cv=LeaveOneOut()))
            same = bool(np.array_equal(peer, result.predicted))
            line += (
                f"; sklearn cross_val_predict {peer_s:.3f} s -> ratio {peer_s / ours_s:.1f}x (same predictions: {same})"
            )
        elif not args.skip_loop:
            loop_s, loop = best_of(1, lambda c=classifier: cross_validate(X, y, folds, PCAFeatures(), c, fast=False))
            same = bool(np.array_equal(loop.predicted, result.predicted))
            line += (
                f"; per-fold loop {loop_s:.3f} s -> batched is {loop_s / ours_s:.1f}x faster (same predictions: {same})"
            )
        print(line, flush=True)


if __name__ == "__main__":
    main()
