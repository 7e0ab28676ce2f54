"""Nested cross-validation: tune the pipeline inside every outer fold, score it only on that fold.

A pipeline chosen by its score on the folds it is then scored on reports an optimistic accuracy
(Varma & Simon, BMC Bioinformatics 7, 91, 2006; Cawley & Talbot, JMLR 11, 2079, 2010). The ``nested``
evaluator takes a declared search space over the run's own config — any key below ``preprocess``,
``feature`` or ``classifier`` — and, for every outer fold (``outer``: any evaluator, e.g. leave one
mouse out), searches it with ``inner`` folds (e.g. ``group_kfold`` on the same key) built from that fold's
training spectra alone; the candidate with the best inner ``metric`` is refitted on the whole outer
training set and predicts the outer test spectra. The outer predictions are the result. ::

    name: nested
    outer: {name: leave_one_group_out, key: mouse}
    inner: {name: group_kfold, key: mouse, n_splits: 5}
    search: grid                  # or optuna (TPE, n_trials per outer fold, seeded)
    metric: balanced_accuracy     # or accuracy
    space:                        # dotted config keys: a list of values, or a range
      preprocess.steps.1.name: [normalize_minmax, snv]
      feature.n_components: {low: 5, high: 25, step: 10}
      classifier: [{name: lda}, {name: svm, C: 1.0}]

A range is ``{low, high, step}`` (inclusive, integers if all three are) or ``{low, high, num, log}``
(``num`` values, log-spaced if ``log``); optuna samples a range continuously unless ``step`` is given.
Per-spectrum preprocessing (no step learns from its training batch) is computed once per distinct
preprocess config for all spectra: each spectrum is processed on its own, so nothing of a test
spectrum reaches another. A pipeline with a learning step (EMSC's reference) is refitted on every
inner and outer training set. :meth:`NestedEvaluator.evaluate` returns, and the ``raman_evaluate``
experiment logs: the outer predictions (accuracy, balanced accuracy and the standard evaluation
artifacts), the parameters chosen in every outer fold and their spread, every inner score, and — with
``search: grid`` and ``report_non_nested`` — each candidate's outer score and the best of them: the
figure a non-nested search would have reported, whose difference to the nested one is the optimism.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from sklearn.metrics import accuracy_score, balanced_accuracy_score

from sensorbot.registry import CLASSIFIER, EVALUATOR, FEATURE, ConfigError, build
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.evaluation.engine import CrossValidation, cross_validate
from sensorbot.spectra.evaluation.folds import Evaluator, Fold, MissingClass
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.preprocessing.pipeline import Pipeline

log = logging.getLogger(__name__)

SEARCHED = ("preprocess", "feature", "classifier")


def expand_values(key: str, spec: Any) -> list[Any]:
    """The grid values of one search-space entry (a list, or a range mapping; see module docs)."""
    where = f"evaluator.space.{key}"
    if isinstance(spec, list | tuple):
        if not spec:
            raise ConfigError(f"{where}: an empty list of values")
        return list(spec)
    if not isinstance(spec, Mapping) or not {"low", "high"} <= set(spec):
        raise ConfigError(f"{where}: expected a list of values or a range {{low, high, step}}, got {spec!r}")
    unknown = set(spec) - {"low", "high", "step", "num", "log"}
    if unknown:
        raise ConfigError(f"{where}: unknown range key {sorted(unknown)[0]!r} (use low, high, step, num, log)")
    low, high = spec["low"], spec["high"]
    if not high >= low:
        raise ConfigError(f"{where}: high ({high}) must be >= low ({low})")
    if "step" in spec:
        step = spec["step"]
        if not step > 0:
            raise ConfigError(f"{where}: step must be > 0, got {step}")
        values = np.arange(low, high + step * 1e-9, step)
        integer = all(isinstance(v, int) for v in (low, high, step))
        return [int(v) for v in values] if integer else [float(v) for v in values]
    if "num" in spec:
        if spec.get("log") and low <= 0:
            raise ConfigError(f"{where}: a log range needs low > 0, got {low}")
        values = np.geomspace(low, high, spec["num"]) if spec.get("log") else np.linspace(low, high, spec["num"])
        return [float(v) for v in values]
    raise ConfigError(f"{where}: a grid needs 'step' or 'num' in the range {dict(spec)}")


@dataclass
class Candidate:
    """One point of the search space: its overrides and the config nodes they produce."""

    overrides: dict[str, Any]
    nodes: dict[str, Any]

    @property
    def label(self) -> str:
        return json.dumps(self.overrides, sort_keys=True, default=str)


def make_candidate(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> Candidate:
    """The base config nodes with ``overrides`` (dotted keys) applied."""
    cfg = OmegaConf.create({k: base.get(k) for k in SEARCHED})
    for key, value in overrides.items():
        try:
            OmegaConf.update(cfg, key, value, merge=False)
        except Exception as exc:  # noqa: BLE001 - OmegaConf raises several types for a bad key path
            raise ConfigError(f"evaluator.space.{key}: cannot set it in the run's config ({exc})") from None
    return Candidate(dict(overrides), OmegaConf.to_container(cfg, resolve=True))


class Prepared:
    """A candidate's built components; predictions for folds given in indices of the whole data set."""

    def __init__(self, candidate: Candidate, data: SpectralSet, cache: dict[str, Any], fast: bool) -> None:
        label = candidate.label
        nodes = candidate.nodes
        self.candidate = candidate
        self.fast = fast
        self.pipeline = Pipeline.from_config(nodes["preprocess"], where=f"candidate {label}: preprocess")
        self.feature = build(FEATURE, nodes["feature"], where=f"candidate {label}: feature")
        self.classifier = build(CLASSIFIER, nodes["classifier"], where=f"candidate {label}: classifier")
        from sensorbot.spectra.classification import pipeline_learns

        self.learns = pipeline_learns(self.pipeline)
        self.data = data
        if not self.learns:
            key = json.dumps(nodes["preprocess"], sort_keys=True, default=str)
            if key not in cache:
                if len(self.pipeline):
                    X, _ = self.pipeline.fit_transform(data.intensities, data.wavenumbers)
                else:
                    X = data.intensities
                cache[key] = X
            self.X = cache[key]
            self.good = np.isfinite(self.X).all(axis=1)

    def cross_validate(self, folds: list[Fold]) -> CrossValidation:
        """Fit on every fold's training spectra, predict its test spectra (indices into the whole set)."""
        if self.learns:
            from sensorbot.spectra.classification import _evaluate_refitting_preprocessing

            result, _, _ = _evaluate_refitting_preprocessing(
                self.data, self.pipeline, self.feature, self.classifier, FixedFolds(folds), self.fast
            )
            return result
        kept = np.flatnonzero(self.good)
        position = np.full(self.good.size, -1)
        position[kept] = np.arange(kept.size)
        local = [
            Fold(position[f.train[self.good[f.train]]], position[f.test[self.good[f.test]]], f.name) for f in folds
        ]
        result = cross_validate(self.X[kept], self.data.labels[kept], local, self.feature, self.classifier, self.fast)
        return expand(result, kept, self.data.labels, folds)


def expand(result: CrossValidation, kept: np.ndarray, labels: np.ndarray, folds: list[Fold]) -> CrossValidation:
    """A result on the rows ``kept`` as one on all rows (rows not kept untested)."""
    n = labels.size
    classes = np.unique(labels.astype(str))
    full = CrossValidation(
        classes=classes,
        labels=labels.astype(str),
        predicted=np.full(n, "", dtype=object),
        probabilities=np.full((n, classes.size), np.nan),
        fold_of=np.full(n, -1),
        folds=folds,
        n_features=result.n_features,
        seconds=result.seconds,
        missing_class_folds=result.missing_class_folds,
    )
    full.predicted[kept] = result.predicted
    full.fold_of[kept] = result.fold_of
    cols = np.searchsorted(classes, result.classes)
    full.probabilities[np.ix_(kept, cols)] = result.probabilities
    full.predicted = full.predicted.astype(str)
    return full


class FixedFolds(Evaluator):
    """Given folds as an evaluator (for the refitting path); a class missing from an inner fold is allowed."""

    missing_class = "allow"

    def __init__(self, folds: list[Fold]) -> None:
        self._folds = folds

    def split(self, data: SpectralSet) -> list[Fold]:
        return self._folds


def score(result: CrossValidation, metric: str) -> float:
    tested = result.tested
    if not tested.any():
        return float("nan")
    truth, predicted = result.labels[tested], result.predicted[tested]
    return float(
        balanced_accuracy_score(truth, predicted) if metric == "balanced_accuracy" else accuracy_score(truth, predicted)
    )


@dataclass
class NestedOutcome:
    """What a nested search found: the outer predictions, the tables to log (artifact name -> table), the
    ``nested.*``/``non_nested.*`` metrics and ``optimism``, and the best non-nested candidate (grid only)."""

    result: CrossValidation
    tables: dict[str, pd.DataFrame]
    metrics: dict[str, float]
    non_nested_best: str | None


@dataclass
class OuterChoice:
    """What the inner search chose for one outer fold."""

    fold: Fold
    candidate: Candidate
    inner_score: float
    trials: list[tuple[Candidate, float]] = field(default_factory=list)


@EVALUATOR.register("nested")
@declared
class NestedEvaluator(Evaluator):
    """Nested cross-validation over a declared search space (module docs); ``split`` gives the outer folds.

    ``outer_``, ``inner_`` (with ``missing_class: allow``) and ``grid_`` are built from the parameters
    when used; construction builds them once to report a bad config at once.
    """

    outer: Annotated[dict[str, Any], Doc("evaluator config of the outer folds")]
    inner: Annotated[dict[str, Any], Doc("evaluator config of the inner folds")]
    space: Annotated[dict[str, Any], Doc("dotted config key -> list of values or range")]
    search: Annotated[
        Literal["grid", "optuna"], Doc("grid: every combination of the space; optuna: n_trials of them per outer fold")
    ] = "grid"
    metric: Literal["balanced_accuracy", "accuracy"] = "balanced_accuracy"
    n_trials: Annotated[int, Ge(1), Doc("optuna trials per outer fold")] = 20
    seed: Annotated[int, Doc("seed of the optuna sampler")] = 0
    report_non_nested: Annotated[bool, Doc("also score every grid candidate on the outer folds")] = True
    missing_class: Annotated[MissingClass, Doc("not used: the outer evaluator's missing_class applies")] = "error"

    def check_relations(self) -> None:
        if not self.space:
            raise ValueError("space is empty: declare at least one config key to tune")
        bad = [k for k in self.space if k.split(".")[0] not in SEARCHED]
        if bad:
            raise ValueError(f"space key {bad[0]!r} must start with one of {', '.join(SEARCHED)}")
        self.outer_, self.inner_, self.grid_  # noqa: B018 - built for their config errors

    @property
    def outer_(self) -> Evaluator:
        return build(EVALUATOR, self.outer, where="evaluator.outer")

    @property
    def inner_(self) -> Evaluator:
        inner = build(EVALUATOR, self.inner, where="evaluator.inner")
        inner.missing_class = "allow"
        return inner

    @property
    def grid_(self) -> dict[str, list[Any]]:
        return {k: expand_values(k, v) for k, v in self.space.items()} if self.search == "grid" else {}

    def split(self, data: SpectralSet) -> list[Fold]:
        return self.outer_.split(data)

    def folds(self, data: SpectralSet) -> list[Fold]:
        """The outer evaluator's checked folds (its ``missing_class`` applies)."""
        return self.outer_.folds(data)

    def candidates(self, base: Mapping[str, Any]) -> list[Candidate]:
        """Every grid point (``search: grid``), in the order of the space's keys and values."""
        keys = list(self.grid_)
        return [
            make_candidate(base, dict(zip(keys, values, strict=True)))
            for values in itertools.product(*self.grid_.values())
        ]

    def inner_folds(self, data: SpectralSet, train: np.ndarray) -> list[Fold]:
        """The inner folds of one outer training set, as indices into the whole ``data``."""
        inner = self.inner_.folds(data.subset(train))
        return [Fold(train[f.train], train[f.test], f.name) for f in inner]

    def tune(self, data: SpectralSet, fold: Fold, base: Mapping[str, Any], prepare: Any) -> OuterChoice:
        """The inner search of one outer fold; only ``fold.train`` spectra are fitted or scored."""
        folds = self.inner_folds(data, fold.train)
        trials: list[tuple[Candidate, float]] = []
        if self.search == "grid":
            for candidate in self.candidates(base):
                trials.append((candidate, score(prepare(candidate).cross_validate(folds), self.metric)))
        else:
            trials = self._optuna(base, folds, prepare)
        finite = [(c, s) for c, s in trials if math.isfinite(s)]
        if not finite:
            raise ValueError(f"nested: no candidate could be scored in outer fold {fold.name!r}")
        best = max(finite, key=lambda t: t[1])  # first of equals: grid order decides ties
        return OuterChoice(fold, best[0], best[1], trials)

    def _optuna(self, base: Mapping[str, Any], folds: list[Fold], prepare: Any) -> list[tuple[Candidate, float]]:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        trials: list[tuple[Candidate, float]] = []

        def objective(trial: Any) -> float:
            overrides = {key: suggest(trial, key, spec) for key, spec in self.space.items()}
            candidate = make_candidate(base, overrides)
            value = score(prepare(candidate).cross_validate(folds), self.metric)
            trials.append((candidate, value))
            return value if math.isfinite(value) else 0.0

        study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=self.seed))
        study.optimize(objective, n_trials=self.n_trials)
        return trials

    def evaluate(self, data: SpectralSet, base: Mapping[str, Any], fast: bool = True) -> NestedOutcome:
        """Tune in every outer fold, predict its test spectra with the choice; ``base`` holds the run's
        ``preprocess``, ``feature`` and ``classifier`` nodes (None where absent) that the space overrides."""
        from sensorbot.spectra.evaluation.results import metric_key

        outer = self.outer_.folds(data)
        cache: dict[str, Any] = {}
        prepared: dict[str, Prepared] = {}

        def prepare(candidate: Candidate) -> Prepared:
            if candidate.label not in prepared:
                prepared[candidate.label] = Prepared(candidate, data, cache, fast)
            return prepared[candidate.label]

        choices = [self.tune(data, fold, base, prepare) for fold in outer]
        result = self.predict_outer(data, outer, choices, prepare)
        metrics: dict[str, float] = {}
        chosen = pd.DataFrame(
            [
                {
                    "fold": c.fold.name,
                    **{k: json.dumps(c.candidate.overrides[k], default=str) for k in self.space},
                    f"inner_{self.metric}": c.inner_score,
                    "outer_accuracy": float(np.mean(result.predicted[c.fold.test] == result.labels[c.fold.test])),
                }
                for c in choices
            ]
        )
        inner_rows = [
            {"fold": c.fold.name, "candidate": cand.label, f"inner_{self.metric}": s}
            for c in choices
            for cand, s in c.trials
        ]
        spread = []
        for key in self.space:
            values = chosen[key].tolist()
            counts = Counter(values)
            mode, mode_count = counts.most_common(1)[0]
            row = {
                "key": key,
                "n_distinct": len(counts),
                "most_chosen": mode,
                "most_chosen_share": mode_count / len(values),
            }
            numeric = [json.loads(v) for v in values]
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in numeric):
                row["std"] = float(np.std(numeric))
            spread.append(row)
            metrics[f"nested.chosen.{metric_key(key)}.n_distinct"] = float(len(counts))
            metrics[f"nested.chosen.{metric_key(key)}.most_chosen_share"] = mode_count / len(values)
        tables = {
            "nested/chosen_per_fold.tsv": chosen,
            "nested/inner_scores.tsv": pd.DataFrame(inner_rows),
            "nested/chosen_spread.tsv": pd.DataFrame(spread),
        }
        metrics["nested.n_candidates_per_fold"] = float(np.mean([len(c.trials) for c in choices]))
        metrics[f"nested.mean_inner_{self.metric}"] = float(np.mean([c.inner_score for c in choices]))
        best_label = None
        if self.search == "grid" and self.report_non_nested:
            rows = []
            for candidate in self.candidates(base):
                r = prepare(candidate).cross_validate(outer)
                rows.append(
                    {
                        "candidate": candidate.label,
                        "accuracy": score(r, "accuracy"),
                        "balanced_accuracy": score(r, "balanced_accuracy"),
                    }
                )
            table = pd.DataFrame(rows).sort_values(self.metric, ascending=False, kind="stable")
            tables["nested/non_nested_scores.tsv"] = table
            best = table.iloc[0]
            best_label = str(best["candidate"])
            metrics[f"non_nested.best_{self.metric}"] = float(best[self.metric])
            metrics["non_nested.best_accuracy"] = float(table["accuracy"].max())
            metrics["non_nested.best_balanced_accuracy"] = float(table["balanced_accuracy"].max())
            metrics["optimism"] = float(best[self.metric]) - score(result, self.metric)
        return NestedOutcome(result, tables, metrics, best_label)

    def predict_outer(
        self, data: SpectralSet, outer: list[Fold], choices: list[OuterChoice], prepare: Any
    ) -> CrossValidation:
        """The outer predictions: each outer fold by its own choice (folds with one choice fitted together)."""
        n = len(data)
        classes = np.unique(data.labels)
        merged = CrossValidation(
            classes=classes,
            labels=data.labels.astype(str),
            predicted=np.full(n, "", dtype=object),
            probabilities=np.full((n, classes.size), np.nan),
            fold_of=np.full(n, -1),
            folds=outer,
            n_features=np.zeros(len(outer)),
        )
        groups: dict[str, list[int]] = {}
        for i, c in enumerate(choices):
            groups.setdefault(c.candidate.label, []).append(i)
        for members in groups.values():
            r = prepare(choices[members[0]].candidate).cross_validate([outer[i] for i in members])
            for j, i in enumerate(members):
                test = outer[i].test[r.fold_of[outer[i].test] == j]
                merged.predicted[test] = r.predicted[test]
                merged.probabilities[test] = np.nan_to_num(r.probabilities[test])
                merged.fold_of[test] = i
                merged.n_features[i] = r.n_features[j]
            merged.missing_class_folds += r.missing_class_folds
            for k, v in r.seconds.items():
                merged.seconds[k] = merged.seconds.get(k, 0.0) + v
        merged.predicted = merged.predicted.astype(str)
        return merged


def suggest(trial: Any, key: str, spec: Any) -> Any:
    """One optuna suggestion for a search-space entry (categorical list, or a range)."""
    if isinstance(spec, list | tuple):
        simple = all(v is None or isinstance(v, bool | int | float | str) for v in spec)
        if simple:
            return trial.suggest_categorical(key, list(spec))
        return spec[trial.suggest_categorical(key, list(range(len(spec))))]
    expand_values(key, {**spec, "step": spec.get("step", 1)} if "num" not in spec else spec)  # validates
    low, high = spec["low"], spec["high"]
    if all(isinstance(v, int) for v in (low, high, spec.get("step", 1))) and not spec.get("log"):
        return trial.suggest_int(key, low, high, step=spec.get("step", 1))
    return trial.suggest_float(key, float(low), float(high), log=bool(spec.get("log")), step=spec.get("step"))
