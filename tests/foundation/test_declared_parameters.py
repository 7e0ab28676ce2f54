"""Declared parameters (sensorbot.registry.declare): one declaration gives the constructor, its checks, the
index entry, the pre-run config check and what sensorbot-list prints."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Annotated

import pytest
from sklearn.base import BaseEstimator, clone

from sensorbot.registry import PREPROCESS, ConfigError
from sensorbot.registry.core import signature_parameters, validate_parameters
from sensorbot.registry.declare import Doc, Ge, Lt, Unit, declared, describe_annotation
from sensorbot.registry.index import annotation_text, load, parse_annotation


@declared
class Probe(BaseEstimator):
    """A declared estimator for these tests."""

    width: Annotated[float, Ge(0), Lt(10), Unit("mm"), Doc("probe width")] = 1.0
    names: list[str] | None = None
    order: int = 2

    def check_relations(self) -> None:
        if self.order > self.width * 10:
            raise ValueError(f"order must be <= 10 x width ({self.width}), got {self.order}")


def test_fields_are_keyword_parameters_that_clone_keeps() -> None:
    probe = Probe(width=2.5, order=3)
    assert probe.get_params() == {"width": 2.5, "names": None, "order": 3}
    assert clone(probe).get_params() == probe.get_params()
    with pytest.raises(TypeError):
        Probe(2.5)  # keyword-only, as YAML gives them


def test_bounds_and_relations_are_checked_on_construction_and_set_params() -> None:
    with pytest.raises(ValueError, match=r"width: -1 is not a valid float >= 0 and < 10, mm \(probe width\)"):
        Probe(width=-1)
    with pytest.raises(ValueError, match="width: 'wide' is not a valid float"):
        Probe(width="wide")
    with pytest.raises(ValueError, match=r"order must be <= 10 x width \(0.1\), got 2"):
        Probe(width=0.1)
    probe = Probe()
    with pytest.raises(ValueError, match="width: 12 is not a valid float >= 0 and < 10"):
        probe.set_params(width=12)
    with pytest.raises(ValueError, match="order must be"):
        Probe(order=11)


def test_a_hand_written_init_is_refused() -> None:
    with pytest.raises(TypeError, match="no hand-written __init__"):

        @declared
        class Handmade:
            def __init__(self, x: int = 1) -> None:
                self.x = x


def test_every_registered_component_is_declared_or_takes_no_parameters() -> None:
    from sensorbot.registry import REGISTRIES
    from sensorbot.registry.declare import check_declared

    handmade = []
    for kind, registry in REGISTRIES.items():
        for name in registry.names():
            cls = registry.get(name)
            if getattr(cls, "__post_init__", None) is check_declared:
                continue
            # a component that is not declared may only inherit a parameterless constructor
            own = [k for k in cls.__mro__ if "__init__" in vars(k) and k.__module__.startswith("sensorbot")]
            if own:
                handmade.append(f"{kind}/{name} ({own[0].__qualname__}.__init__)")
    assert handmade == []


def test_a_declared_library_subclass_keeps_the_library_defaults_of_what_it_does_not_expose() -> None:
    import numpy as np
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    from sklearn.linear_model import LogisticRegression
    from sklearn.neighbors import KNeighborsClassifier

    from sensorbot.spectra.classifiers.knn import KNNClassifier
    from sensorbot.spectra.classifiers.lda import LDAClassifier
    from sensorbot.spectra.classifiers.logistic import LogisticClassifier

    rng = np.random.default_rng(3)
    X = rng.normal(size=(60, 4)) + np.repeat([[0.0], [1.5], [3.0]], 20, axis=0)
    y = np.repeat(["a", "b", "c"], 20)
    for ours, library in [
        (KNNClassifier(n_neighbors=3), KNeighborsClassifier),
        (LDAClassifier(solver="lsqr", shrinkage="auto"), LinearDiscriminantAnalysis),
        (LogisticClassifier(C=0.5), LogisticRegression),
    ]:
        theirs = library(**ours.get_params())
        hidden = set(theirs.get_params()) - set(ours.get_params())
        assert hidden, library
        assert {k: getattr(ours, k) for k in hidden} == {k: getattr(theirs, k) for k in hidden}
        np.testing.assert_array_equal(clone(ours).fit(X, y).predict_proba(X), theirs.fit(X, y).predict_proba(X))


def test_the_index_round_trips_constraints_and_lists_them() -> None:
    annotation = signature_parameters(Probe)[0].annotation_given
    assert parse_annotation(annotation_text(annotation)) == annotation
    assert describe_annotation(annotation) == "float >= 0 and < 10, mm (probe width)"


def test_a_declared_component_is_checked_from_the_index_before_anything_is_imported() -> None:
    entry = load()["preprocess"]["savgol"]
    assert "Ge(ge=3)" in next(p["type"] for p in entry["parameters"] if p["name"] == "window")
    code = (
        "import sys\n"
        "from sensorbot.registry import PREPROCESS\n"
        "from sensorbot.registry.core import validate_parameters\n"
        "try:\n"
        "    validate_parameters(PREPROCESS, 'savgol', {'window': 1}, 'preprocess.steps.2', 'conf/preprocess/x.yaml')\n"
        "except ValueError as exc:\n"
        "    print(exc)\n"
        "print('sensorbot.spectra.preprocessing.savgol' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[0].startswith("preprocess.steps.2.window (in conf/preprocess/x.yaml): 1 is not a valid int >= 3, points")
    assert out[1] == "False"


def test_sensorbot_list_prints_bounds_units_and_descriptions() -> None:
    from sensorbot.cli.list_components import describe

    text = describe(["preprocess"])
    assert "window: int >= 3, points (odd window length) (default 11)" in text


def test_in_process_validation_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"preprocess.steps.0.deriv: -1 is not a valid int >= 0"):
        validate_parameters(PREPROCESS, "savgol", {"deriv": -1}, "preprocess.steps.0", None)
    assert json.dumps(validate_parameters(PREPROCESS, "savgol", {"window": 7}, "p", None)) == '{"window": 7}'
