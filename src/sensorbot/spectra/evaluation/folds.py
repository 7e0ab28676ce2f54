"""Evaluators (registered ``evaluator`` components): how spectra are split into training and test folds.

``leave_one_out`` is the seed's evaluation (§3.5.4: train on all spectra but one, classify the one
left out, repeat for every spectrum). ``leave_one_group_out`` holds out every spectrum of one value
of a metadata field at a time (patient, mouse, instrument, lot), so a group is never on both sides;
``split`` trains on spectra whose metadata match some values and tests on others (e.g. train water ∈
{FW, ref}, test water = SW); ``stratified_kfold`` is scikit-learn's stratified k-fold and ``group_kfold``
its stratified group k-fold (k folds, no group on both sides; the inner folds of ``nested``, see nested.py).

A class that is absent from a fold's training spectra but present in its test spectra cannot be
predicted by that fold. With ``missing_class: error`` (default) this is a clear error naming the fold
and the class (under leave-one-out it means the class has a single spectrum); with ``allow`` the
fold is trained on the classes it has, the affected spectra count as misclassified and the results
report how many folds were affected (``n_folds_missing_class``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

from sensorbot.registry import EVALUATOR, ConfigError
from sensorbot.registry.declare import Doc, Ge, declared
from sensorbot.spectra.model import SpectralSet

MissingClass = Literal["error", "allow"]
MissingClassOption = Annotated[
    MissingClass, Doc("a test class absent from a fold's training spectra: error, or allow (misclassified)")
]
NSplits = Annotated[int, Ge(2), Doc("number of folds")]


@dataclass(frozen=True)
class Fold:
    """One train/test split: integer indices into the evaluated set, and a human-readable name."""

    train: np.ndarray
    test: np.ndarray
    name: str


def group_values(data: SpectralSet, key: str, where: str) -> np.ndarray:
    """The metadata field ``key`` (or ``label``) as strings, one per spectrum; a clear error if absent."""
    if key == "label":
        return data.labels.astype(str)
    if key not in data.metadata.columns:
        fields = ", ".join(["label", *map(str, data.metadata.columns)])
        raise ConfigError(f"{where}: the spectra have no metadata field {key!r}; available fields: {fields}")
    values = data.metadata[key]
    if values.isna().any():
        missing = np.flatnonzero(values.isna().to_numpy())[:5].tolist()
        raise ConfigError(f"{where}: metadata field {key!r} is empty for spectra {missing} (first few)")
    return values.astype(str).to_numpy()


class Evaluator(ABC):
    """Base class of evaluators: :meth:`folds` splits a spectral set; checks are shared."""

    missing_class: MissingClass = "error"

    @abstractmethod
    def split(self, data: SpectralSet) -> list[Fold]:
        """The folds of ``data`` (before checks)."""

    @property
    def kind(self) -> str:
        return getattr(self, "registered_name", type(self).__name__)

    def folds(self, data: SpectralSet) -> list[Fold]:
        """The checked folds: disjoint train/test, non-empty, classes covered (or allowed to miss)."""
        folds = self.split(data)
        if not folds:
            raise ConfigError(f"evaluator {self.kind!r}: produced no folds for {len(data)} spectra")
        for fold in folds:
            if fold.train.size == 0 or fold.test.size == 0:
                raise ConfigError(f"evaluator {self.kind!r}: fold {fold.name!r} has an empty train or test set")
            if np.intersect1d(fold.train, fold.test).size:
                raise AssertionError(f"fold {fold.name!r} shares spectra between train and test")
            if self.missing_class == "error":
                absent = sorted(set(data.labels[fold.test]) - set(data.labels[fold.train]))
                if absent:
                    raise ConfigError(self._missing_class_message(data, fold, absent))
        return folds

    def _missing_class_message(self, data: SpectralSet, fold: Fold, absent: list[str]) -> str:
        single = [c for c in absent if np.count_nonzero(data.labels == c) == 1]
        why = (
            f" (class {single[0]!r} has a single spectrum, so leaving it out leaves none to train on)" if single else ""
        )
        return (
            f"evaluator {self.kind!r}: fold {fold.name!r} tests class {absent[0]!r} but has no training "
            f"spectrum of it{why}. Remove or merge the class, or set evaluator.missing_class=allow to count "
            "such spectra as misclassified."
        )


@EVALUATOR.register("leave_one_out")
@declared
class LeaveOneOutEvaluator(Evaluator):
    """Every spectrum once as the test set, trained on all others (seed §3.5.4)."""

    missing_class: MissingClassOption = "error"

    def split(self, data: SpectralSet) -> list[Fold]:
        n = len(data)
        if n < 2:
            raise ConfigError(f"leave_one_out needs at least 2 spectra, got {n}")
        everything = np.arange(n)
        return [Fold(np.delete(everything, i), np.array([i]), f"spectrum {i}") for i in range(n)]


@EVALUATOR.register("leave_one_group_out")
@declared
class LeaveOneGroupOutEvaluator(Evaluator):
    """Hold out all spectra of one value of metadata field ``key`` per fold (patient, mouse, instrument)."""

    key: Annotated[str, Doc("metadata field whose values are the groups")]
    missing_class: MissingClassOption = "error"

    def split(self, data: SpectralSet) -> list[Fold]:
        groups = group_values(data, self.key, "evaluator.key")
        values = sorted(set(groups.tolist()))
        if len(values) < 2:
            raise ConfigError(
                f"evaluator.key: leave_one_group_out on {self.key!r} needs at least 2 groups, found {values}"
            )
        return [Fold(np.flatnonzero(groups != v), np.flatnonzero(groups == v), f"{self.key}={v}") for v in values]


@EVALUATOR.register("split")
@declared
class SplitEvaluator(Evaluator):
    """One fold: train on spectra whose field ``key`` is in ``train``, test on those in ``test``."""

    key: Annotated[str, Doc("metadata field that splits the spectra")]
    train: Annotated[list[str], Doc("values of key trained on")]
    test: Annotated[list[str], Doc("values of key tested on")]
    missing_class: MissingClassOption = "error"

    def check_relations(self) -> None:
        overlap = sorted(set(map(str, self.train)) & set(map(str, self.test)))
        if overlap:
            raise ValueError(f"train/test: values {overlap} are in both train and test; each must be on one side")

    def split(self, data: SpectralSet) -> list[Fold]:
        groups = group_values(data, self.key, "evaluator.key")
        train = np.flatnonzero(np.isin(groups, [str(v) for v in self.train]))
        test = np.flatnonzero(np.isin(groups, [str(v) for v in self.test]))
        if train.size == 0 or test.size == 0:
            raise ConfigError(
                f"evaluator: split on {self.key!r} selects {train.size} training spectra ({self.train}) and "
                f"{test.size} test spectra ({self.test}); values present: {sorted(set(groups.tolist()))}"
            )
        name = f"{self.key}∈{{{','.join(map(str, self.train))}}}→{{{','.join(map(str, self.test))}}}"
        return [Fold(train, test, name)]


@EVALUATOR.register("stratified_kfold")
@declared
class StratifiedKFoldEvaluator(Evaluator):
    """scikit-learn's stratified k-fold (class proportions kept in every fold), shuffled with ``seed``."""

    n_splits: NSplits = 5
    shuffle: bool = True
    seed: Annotated[int, Doc("seed of the shuffle")] = 0
    missing_class: MissingClassOption = "error"

    def split(self, data: SpectralSet) -> list[Fold]:
        counts = {c: int(np.count_nonzero(data.labels == c)) for c in data.classes}
        too_small = {c: k for c, k in counts.items() if k < self.n_splits}
        if too_small and self.missing_class == "error":
            raise ConfigError(
                f"evaluator.n_splits: {self.n_splits} folds but classes {too_small} have fewer spectra than "
                "folds; lower n_splits or set evaluator.missing_class=allow"
            )
        splitter = StratifiedKFold(
            self.n_splits, shuffle=self.shuffle, random_state=self.seed if self.shuffle else None
        )
        return [
            Fold(train, test, f"fold {i}")
            for i, (train, test) in enumerate(splitter.split(np.zeros(len(data)), data.labels))
        ]


@EVALUATOR.register("group_kfold")
@declared
class GroupKFoldEvaluator(Evaluator):
    """k folds with every value of metadata field ``key`` (mouse, patient) in exactly one, class proportions
    kept as far as the groups allow (scikit-learn's ``StratifiedGroupKFold``, shuffled with ``seed``)."""

    key: Annotated[str, Doc("metadata field whose values are the groups")]
    n_splits: NSplits = 5
    shuffle: bool = True
    seed: Annotated[int, Doc("seed of the shuffle")] = 0
    missing_class: MissingClassOption = "error"

    def split(self, data: SpectralSet) -> list[Fold]:
        groups = group_values(data, self.key, "evaluator.key")
        n_groups = len(set(groups.tolist()))
        if n_groups < self.n_splits:
            raise ConfigError(
                f"evaluator.n_splits: group_kfold on {self.key!r} asks for {self.n_splits} folds but there are "
                f"only {n_groups} groups"
            )
        splitter = StratifiedGroupKFold(
            self.n_splits, shuffle=self.shuffle, random_state=self.seed if self.shuffle else None
        )
        return [
            Fold(train, test, f"{self.key} fold {i}")
            for i, (train, test) in enumerate(splitter.split(np.zeros(len(data)), data.labels, groups))
        ]
