"""A preprocessing pipeline built from a list of step configs (``conf/preprocess/*.yaml``, seed §3.5.3).

::

    # conf/preprocess/default.yaml
    steps:
      - name: median_filter
        window: 5
      - name: wavelet_denoise
      - name: adaptive_minmax
      - name: normalize_minmax

``Pipeline.from_config(node, where="preprocess", source="conf/preprocess/default.yaml")`` builds every
step through the ``preprocess`` registry (typed, validated, "did you mean" errors naming the file and the
list index). ``fit``/``transform``/``fit_transform`` take and return ``(X, wavenumbers)``.

Spectra that fail in any step are carried as NaN rows to the end, never dropped: ``failures_`` maps
the row index (in the batch given to ``transform``) to ``"step <i> (<name>): <reason>"``, and later
steps do not see the failed rows again. With ``on_failure: raise`` a failure raises instead.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from sklearn.base import BaseEstimator

from sensorbot.registry import PREPROCESS, ConfigError, build, to_plain
from sensorbot.spectra.model import SpectralSet
from sensorbot.spectra.preprocessing.base import PreprocessStep, check_batch

log = logging.getLogger(__name__)


class PreprocessingFailed(ValueError):
    """Raised by a pipeline with ``on_failure="raise"``; ``failures`` maps row index to reason."""

    def __init__(self, failures: Mapping[int, str]) -> None:
        self.failures = dict(failures)
        shown = "; ".join(f"spectrum {i}: {r}" for i, r in list(self.failures.items())[:5])
        more = f" (and {len(self.failures) - 5} more)" if len(self.failures) > 5 else ""
        super().__init__(f"preprocessing failed for {len(self.failures)} spectra: {shown}{more}")


class Pipeline(BaseEstimator):
    """Steps applied in order to a batch and its axis.

    ``steps`` is the list of step configs (``{"name": ..., **params}``); the built steps are in
    ``self.steps_``. ``on_failure``: ``"report"`` keeps failed spectra as NaN rows and lists them in
    ``failures_`` (logged as a warning); ``"raise"`` raises :class:`PreprocessingFailed`.
    """

    def __init__(
        self,
        steps: Sequence[Mapping[str, Any] | str] = (),
        on_failure: Literal["report", "raise"] = "report",
        where: str = "preprocess.steps",
        source: str | None = None,
    ) -> None:
        self.steps = steps
        self.on_failure = on_failure
        self.where = where
        self.source = source
        if on_failure not in ("report", "raise"):
            raise ConfigError(f"{where}: on_failure must be 'report' or 'raise', got {on_failure!r}")
        plain = to_plain(steps)
        if isinstance(plain, str | Mapping) or not isinstance(plain, Sequence):
            raise ConfigError(
                f"{where}{f' (in {source})' if source else ''}: 'steps' must be a list of step configs "
                f"(each with a 'name'), got {plain!r}"
            )
        self.steps_: list[PreprocessStep] = [
            build(PREPROCESS, step, where=f"{where}[{i}]", source=source) for i, step in enumerate(plain)
        ]

    @classmethod
    def from_config(
        cls, node: Mapping[str, Any] | Sequence[Any] | None, where: str = "preprocess", source: str | None = None
    ) -> Pipeline:
        """Build from a preprocess config node: ``{"steps": [...], "on_failure": ...}`` or a bare list."""
        node = to_plain(node)
        if node is None:
            return cls([], where=f"{where}.steps", source=source)
        if isinstance(node, Mapping):
            unknown = sorted(set(node) - {"steps", "on_failure"})
            if unknown:
                raise ConfigError(
                    f"{where}{f' (in {source})' if source else ''}: unknown key {unknown[0]!r} in a "
                    "preprocess config; expected 'steps' (a list of step configs) and optionally 'on_failure'"
                )
            return cls(
                node.get("steps") or [],
                on_failure=node.get("on_failure", "report"),
                where=f"{where}.steps",
                source=source,
            )
        return cls(node, where=f"{where}.steps", source=source)

    def __len__(self) -> int:
        return len(self.steps_)

    def fit(self, X: np.ndarray, wavenumbers: np.ndarray) -> Pipeline:
        """Fit every step on the output of the previous ones; returns ``self``."""
        self.fit_transform(X, wavenumbers)
        return self

    def fit_transform(self, X: np.ndarray, wavenumbers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._run(X, wavenumbers, fit=True)

    def transform(self, X: np.ndarray, wavenumbers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply the steps in order; returns ``(X_new, wavenumbers_new)``, failed rows NaN."""
        return self._run(X, wavenumbers, fit=False)

    def transform_set(self, spectra: SpectralSet) -> SpectralSet:
        """Transform a :class:`SpectralSet`; labels and metadata are kept, failed spectra are NaN rows."""
        X, axis = self.transform(spectra.intensities, spectra.wavenumbers)
        return SpectralSet(axis, X, spectra.labels.copy(), spectra.metadata.copy())

    def _run(self, X: np.ndarray, wavenumbers: np.ndarray, fit: bool) -> tuple[np.ndarray, np.ndarray]:
        X, axis = check_batch(X, wavenumbers, "preprocess pipeline")
        alive = np.arange(X.shape[0])
        failures: dict[int, str] = {}
        current = X
        for i, step in enumerate(self.steps_):
            if fit:
                step.fit(current, axis)
            current, axis = step.transform(current, axis)
            if step.failures_:
                for row, reason in step.failures_.items():
                    failures[int(alive[row])] = f"step {i} ({step.step_name}): {reason}"
                keep = np.ones(current.shape[0], dtype=bool)
                keep[list(step.failures_)] = False
                alive, current = alive[keep], current[keep]
        result = np.full((X.shape[0], current.shape[1]), np.nan)
        result[alive] = current
        self.failures_ = dict(sorted(failures.items()))
        if failures:
            if self.on_failure == "raise":
                raise PreprocessingFailed(self.failures_)
            log.warning("%s", PreprocessingFailed(self.failures_))
        if fit:
            self.n_features_in_ = X.shape[1]
        return result, axis

    def trace(
        self, X: np.ndarray, wavenumbers: np.ndarray
    ) -> list[tuple[PreprocessStep | None, np.ndarray, np.ndarray]]:
        """Run the (fitted) steps on a few spectra, keeping every intermediate result.

        Returns ``[(step, X_in, axis_in), ...]`` plus a final ``(None, X_out, axis_out)``; after the call
        each step still holds its per-spectrum state for the traced rows (e.g. ``background_``), for plots.
        """
        current, axis = check_batch(X, wavenumbers, "preprocess pipeline")
        stages: list[tuple[PreprocessStep | None, np.ndarray, np.ndarray]] = []
        for step in self.steps_:
            stages.append((step, current, axis))
            current, axis = step.transform(current, axis)
        stages.append((None, current, axis))
        return stages

    def describe(self) -> str:
        """One line per step: index, registered name and parameters."""
        return "\n".join(f"{i}: {s.step_name}({s._describe_params()})" for i, s in enumerate(self.steps_))
