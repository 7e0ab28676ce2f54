"""``raman_loo``: the seed's leave-one-out evaluation (§3.5.4, §3.6 Tables 3.1–3.4).

Every spectrum is classified by the pipeline (PCA recomputed and classifier retrained) fitted on
all the others; results per spectrum and per group, pie charts and timings as ``raman_evaluate``.
"""

from __future__ import annotations

from typing import Any

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.raman_evaluate import RamanEvaluate
from sensorbot.registry import EXPERIMENT
from sensorbot.spectra.evaluation.folds import Evaluator, LeaveOneOutEvaluator, MissingClass


@EXPERIMENT.register("raman_loo")
class RamanLeaveOneOut(RamanEvaluate):
    """Leave-one-out over the selected spectra; ``missing_class`` as the ``leave_one_out`` evaluator."""

    def __init__(
        self,
        select: dict[str, Any] | None = None,
        exclude: dict[str, Any] | None = None,
        label_key: str | None = None,
        relabel: dict[str, str] | None = None,
        resample: dict[str, Any] | None = None,
        fast: bool = True,
        missing_class: MissingClass = "error",
    ) -> None:
        super().__init__(select, exclude, label_key, relabel, resample, fast)
        self.missing_class = missing_class

    def evaluator(self, ctx: RunContext) -> Evaluator:
        return LeaveOneOutEvaluator(missing_class=self.missing_class)
