"""``raman_loo``: the seed's leave-one-out evaluation (§3.5.4, §3.6 Tables 3.1–3.4).

Every spectrum is classified by the pipeline (PCA recomputed and classifier retrained) fitted on
all the others; results per spectrum and per group, pie charts and timings as ``raman_evaluate``.
"""

from __future__ import annotations

from sensorbot.experiments.base import RunContext
from sensorbot.experiments.raman_evaluate import RamanEvaluate
from sensorbot.registry import EXPERIMENT
from sensorbot.registry.declare import declared
from sensorbot.spectra.evaluation.folds import Evaluator, LeaveOneOutEvaluator, MissingClass


@EXPERIMENT.register("raman_loo")
@declared
class RamanLeaveOneOut(RamanEvaluate):
    """Leave-one-out over the selected spectra; ``missing_class`` as the ``leave_one_out`` evaluator."""

    missing_class: MissingClass = "error"

    def evaluator(self, ctx: RunContext) -> Evaluator:
        return LeaveOneOutEvaluator(missing_class=self.missing_class)
