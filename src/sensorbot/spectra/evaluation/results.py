"""Results of a cross-validation: metrics, the seed's per-group accuracy table, predictions, per-fold rows.

Seed §3.5.4: results per spectrum and per group, summarised in pie charts (Figure 3.5) or saved to a
tab-delimited text file; §3.6 Tables 3.2–3.4: one row per classifier, one accuracy column per group.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from sklearn.metrics import accuracy_score, balanced_accuracy_score, confusion_matrix

from sensorbot.spectra.evaluation.engine import CrossValidation


def metric_key(text: str) -> str:
    """A class or group name usable inside an MLflow metric name (letters, digits, ``_ - . /``)."""
    return "".join(c if c.isalnum() or c in "_-./" else "_" for c in str(text)) or "_"


def metrics(result: CrossValidation) -> dict[str, float]:
    """Flat metrics: accuracy, balanced accuracy, per-class accuracy (recall), fold and timing figures."""
    tested = result.tested
    truth, predicted = result.labels[tested], result.predicted[tested]
    out: dict[str, float] = {
        "accuracy": float(accuracy_score(truth, predicted)),
        "balanced_accuracy": float(balanced_accuracy_score(truth, predicted)),
        "n_spectra_tested": float(tested.sum()),
        "n_folds": float(len(result.folds)),
        "n_folds_missing_class": float(result.missing_class_folds),
        "mean_n_features": float(result.n_features.mean()),
        "mean_confidence_percent": float(np.nanmean(result.confidence_percent[tested])),
    }
    for cls in np.unique(truth):
        rows = truth == cls
        out[f"accuracy.{metric_key(cls)}"] = float(np.mean(predicted[rows] == cls))
    for name, seconds in result.seconds.items():
        out[f"time_{name}"] = float(seconds)
    return out


def accuracy_table(results: dict[str, CrossValidation]) -> str:
    """The seed's Tables 3.2–3.4 layout (tab-delimited): one row per classifier, accuracy % per group."""
    groups = sorted(set().union(*(np.unique(r.labels[r.tested]).tolist() for r in results.values())))
    lines = ["classifier\t" + "\t".join(f"{g} accuracy (%)" for g in groups) + "\toverall accuracy (%)"]
    for name, r in results.items():
        truth, predicted = r.labels[r.tested], r.predicted[r.tested]
        cells = []
        for g in groups:
            rows = truth == g
            cells.append(f"{100 * np.mean(predicted[rows] == g):.1f}" if rows.any() else "")
        lines.append(f"{name}\t" + "\t".join(cells) + f"\t{100 * np.mean(truth == predicted):.1f}")
    return "\n".join(lines) + "\n"


def predictions_frame(result: CrossValidation, metadata: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per tested spectrum: index, fold, true and predicted class, confidence %, probabilities."""
    tested = np.flatnonzero(result.tested)
    frame = pd.DataFrame(
        {
            "index": tested,
            "fold": [result.folds[f].name for f in result.fold_of[tested]],
            "true": result.labels[tested],
            "predicted": result.predicted[tested],
            "correct": result.labels[tested] == result.predicted[tested],
            "confidence_percent": np.round(result.confidence_percent[tested], 3),
        }
    )
    if metadata is not None and len(metadata.columns):
        keep = [c for c in metadata.columns if c not in frame.columns][:8]
        frame = pd.concat([frame, metadata.iloc[tested][keep].reset_index(drop=True)], axis=1)
    for j, cls in enumerate(result.classes):
        frame[f"p_{cls}"] = np.round(result.probabilities[tested, j], 6)
    return frame


def confusion_frame(result: CrossValidation) -> pd.DataFrame:
    """Confusion matrix (rows: true class, columns: predicted class) over all classes."""
    tested = result.tested
    matrix = confusion_matrix(result.labels[tested], result.predicted[tested], labels=result.classes)
    return pd.DataFrame(matrix, index=pd.Index(result.classes, name="true"), columns=result.classes)


def per_fold_frame(result: CrossValidation) -> pd.DataFrame:
    """Accuracy and size of each fold (for grouped evaluation: the accuracy per held-out group)."""
    rows = []
    for i, fold in enumerate(result.folds):
        t = fold.test
        rows.append(
            {
                "fold": fold.name,
                "n_train": fold.train.size,
                "n_test": t.size,
                "n_features": int(result.n_features[i]),
                "accuracy": float(np.mean(result.predicted[t] == result.labels[t])),
            }
        )
    return pd.DataFrame(rows)
