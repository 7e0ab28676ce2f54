"""Every one-dimensional baseline method of pybaselines as a registered ``preprocess`` step.

pybaselines (Erb, https://github.com/derb12/pybaselines, BSD-3) implements some sixty published baseline
algorithms — the Whittaker family (asls, arpls, airpls, drpls, iarpls, aspls, psalsa, ...), penalised
splines, polynomials, morphological filters (mor, imor, rolling_ball, tophat, ...), smoothing (snip,
swima, ipsa, noise_median, ...), classification (dietrich, golotvin, fastchrom, fabc, rubberband, ...),
optimisers and beads. Nothing here re-implements them: at import, one step class per method of
:class:`pybaselines.Baseline` is generated from the library itself. Its parameters are the method's
own keyword parameters, defaults from its signature, types read from its numpydoc ``Parameters``
section (``lam : float, optional`` → ``float``, ``{2, 4, 6, 8}`` → ``Literal[2, 4, 6, 8]``, a ``None``
default adds ``| None``). Each step is a declared component (:mod:`sensorbot.registry.declare`), so
the registry validates YAML values, the constructor and ``set_params`` check them, like every other step's.
Parameters that cannot come from YAML are left out: per-point arrays (``weights``, ``roi``, an array
``alpha``), ``return_coef`` (only changes what the library returns) and deprecated ones.

The step name is the pybaselines method name (``asls``, ``snip``, ...); where sensorbot has its own
implementation under that name (``adaptive_minmax.py``; ``modpoly`` and ``imodpoly`` in ``modpoly.py``)
the library's is ``pybaselines_<name>``. The step fits each spectrum with ``x_data`` = its wavenumber
axis (cm⁻¹) and subtracts the fit; the fit is ``background_``. Parameters in points (``half_window``)
or of the library's scaling (``lam``) mean what pybaselines documents. ``collab_pls`` fits the whole
batch jointly, as the library intends; every other method is called once per spectrum, because the
library's 1-D API has no batch form. A spectrum the library rejects fails alone (NaN row, reason in
``failures_``).

:data:`SPEC` records what was generated (method → parameter → documented type and default); the tests
compare it with a stored copy, so a pybaselines release that adds, removes or changes a method or
parameter fails the tests until the copy is reviewed and updated.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import inspect
import re
import types
from typing import Any, ClassVar, Literal, Union

import numpy as np
import pybaselines
from pybaselines import Baseline

from sensorbot.registry import PREPROCESS
from sensorbot.registry.declare import declared
from sensorbot.spectra.preprocessing.base import PreprocessStep

#: sensorbot's own components of these names stay; the library's are registered as ``pybaselines_<name>``.
OWN_NAMES = frozenset({"adaptive_minmax", "modpoly", "imodpoly"})
#: Methods whose input is the whole batch ``(n_spectra, n_points)`` rather than one spectrum.
BATCH_METHODS = frozenset({"collab_pls"})
#: Outputs-only switches: they change what the library returns, not the baseline.
OUTPUT_ONLY = frozenset({"return_coef"})

_EXCLUDED = object()
_DOC_PARAM = re.compile(r"^(\w+) : (.+)$")

#: Parameters whose documented type could not be translated (shown as ``any``); the tests require none.
UNTYPED: list[tuple[str, str, str]] = []


def documented_types(method: Any) -> dict[str, str]:
    """``{parameter: type text}`` from the numpydoc ``Parameters`` section of a pybaselines method."""
    doc = inspect.getdoc(method) or ""
    section = doc.split("Parameters\n----------\n", 1)[-1].split("\nReturns\n", 1)[0]
    out = {}
    for line in section.splitlines():
        match = _DOC_PARAM.match(line)
        if match:
            out[match.group(1)] = match.group(2).strip()
    return out


def _alternative(text: str) -> Any:
    """The annotation of one ``or``-alternative of a numpydoc type, ``None`` when not expressible in YAML."""
    simple = {"float": float, "int": int, "bool": bool, "str": str, "None": type(None), "dict": dict[str, Any]}
    if text in simple:
        return simple[text]
    if text.startswith("{") and text.endswith("}"):
        return Literal[tuple(ast.literal_eval(f"[{text[1:-1]}]"))]
    if text.replace(" ", "") in ("Sequence(int,int)", "Sequence(float,float)"):
        item = int if "int" in text else float
        return tuple[item, item]
    if text.replace(" ", "") == "Sequence[int,...]":
        return list[int]
    if text == "array-like, shape (L, 2)":  # (x, y) points
        return list[tuple[float, float]]
    if text == "array-like, shape (M, 2)":  # index ranges [start, stop), open ends as null
        return list[tuple[int | None, int | None]]
    if text == "array-like":
        return list[float]
    if text in ("Callable", "slice"):
        return None
    raise KeyError(text)


def annotation_for(type_text: str, default: Any) -> Any:
    """The YAML-facing annotation of a documented pybaselines parameter, or ``_EXCLUDED``."""
    text = re.sub(r",\s*(optional|deprecated)\b", "", type_text).strip()
    if "deprecated" in type_text or re.search(r"shape\s*\(N,\)", text):
        return _EXCLUDED
    options = [_alternative(part.strip()) for part in text.split(" or ")]
    options = [o for o in options if o is not None]
    if not options:
        return _EXCLUDED
    if float in options and type(default) is int and int not in options:
        options.insert(0, int)  # documented float, integer default (max_iter_2): keep integers integers
    if default is None and type(None) not in options:
        options.append(type(None))
    return options[0] if len(options) == 1 else Union[tuple(options)]  # noqa: UP007 - built at run time


def library_types() -> dict[str, str]:
    """Each parameter name's documented type across all methods where that type is unique.

    Fills in a parameter that one method leaves undocumented (``mpspline``'s ``pad_kwargs``) from the
    rest of the library.
    """
    seen: dict[str, set[str]] = {}
    for name in _baseline_methods():
        for key, text in documented_types(getattr(Baseline, name)).items():
            seen.setdefault(key, set()).add(text)
    return {key: texts.pop() for key, texts in seen.items() if len(texts) == 1}


def method_parameters(method: Any, fallback: dict[str, str]) -> list[inspect.Parameter]:
    """The generated keyword parameters of one pybaselines method (see module docs)."""
    docs = fallback | documented_types(method)
    params = []
    for p in list(inspect.signature(method).parameters.values())[1:]:
        if p.name == "data" or p.name in OUTPUT_ONLY or p.kind is not inspect.Parameter.POSITIONAL_OR_KEYWORD:
            continue
        type_text = docs.get(p.name)
        try:
            annotation = annotation_for(type_text, p.default) if type_text else Any
        except KeyError as exc:
            annotation = Any
            UNTYPED.append((method.__name__, p.name, str(exc)))
        if type_text is None:
            UNTYPED.append((method.__name__, p.name, "(undocumented)"))
        if annotation is _EXCLUDED:
            continue
        keyword = inspect.Parameter.KEYWORD_ONLY
        params.append(inspect.Parameter(p.name, keyword, default=p.default, annotation=annotation))
    return params


class PybaselinesStep(PreprocessStep):
    """Base of the generated steps: subtract the pybaselines ``method`` fit from every spectrum."""

    library_method: ClassVar[str] = ""
    per_spectrum = ("background_",)

    def min_points(self) -> int:
        return 3

    def library_parameters(self) -> dict[str, Any]:
        """The keyword arguments this step passes to the pybaselines method."""
        return self.get_params(deep=False)

    def _transform(
        self, X: np.ndarray, wavenumbers: np.ndarray, failures: dict[int, str]
    ) -> tuple[np.ndarray, np.ndarray]:
        fitter = getattr(Baseline(x_data=wavenumbers, assume_sorted=True), self.library_method)
        params = self.library_parameters()
        background = np.full_like(X, np.nan)
        if self.library_method in BATCH_METHODS:
            if X.shape[0]:
                background[:] = fitter(X, **params)[0]
        else:
            for i, row in enumerate(X):  # the library fits one spectrum per call
                try:
                    background[i] = fitter(row, **params)[0]
                except (ValueError, np.linalg.LinAlgError, ArithmeticError) as exc:
                    failures[i] = f"pybaselines {self.library_method}: {exc}"
        self.background_ = background
        return X - background, wavenumbers


def _class_name(name: str) -> str:
    return "".join(part.title() for part in name.split("_")) + "Baseline"


def _field(default: Any) -> Any:
    # a list or dict default would be shared between instances: each gets its own copy
    if isinstance(default, list | dict | set):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default))
    return default


def _make_step(method_name: str, fallback: dict[str, str]) -> type[PybaselinesStep]:
    method = getattr(Baseline, method_name)
    params = method_parameters(method, fallback)
    summary = (inspect.getdoc(method) or method_name).split("\n", 1)[0].rstrip(".")
    name = f"pybaselines_{method_name}" if method_name in OWN_NAMES else method_name
    namespace = {
        "__module__": __name__,
        "__doc__": f"pybaselines ``{method_name}``: {summary} (see module docs).",
        "__annotations__": {p.name: p.annotation for p in params},
        "library_method": method_name,
        **{p.name: _field(p.default) for p in params},
    }
    cls = types.new_class(_class_name(method_name), (PybaselinesStep,), exec_body=lambda ns: ns.update(namespace))
    return PREPROCESS.register(name)(declared(cls))


def _baseline_methods() -> list[str]:
    return sorted(n for n, m in inspect.getmembers(Baseline, inspect.isfunction) if not n.startswith("_"))


#: ``{registered name: class}`` of the generated steps.
STEPS: dict[str, type[PybaselinesStep]] = {}
_FALLBACK = library_types()
for _method in _baseline_methods():
    _cls = _make_step(_method, _FALLBACK)
    globals()[_cls.__name__] = _cls  # importable by name, so fitted pipelines pickle
    STEPS[_cls.registered_name] = _cls  # type: ignore[attr-defined]


def _spec_default(value: Any) -> Any:
    return list(map(_spec_default, value)) if isinstance(value, tuple | list) else value


#: What was generated: ``{method: {parameter: [documented type, default]}}`` plus the library version.
SPEC: dict[str, Any] = {
    "pybaselines": pybaselines.__version__,
    "methods": {
        cls.library_method: {
            p.name: [
                (_FALLBACK | documented_types(getattr(Baseline, cls.library_method))).get(p.name, ""),
                _spec_default(p.default),
            ]
            for p in inspect.signature(cls.__init__).parameters.values()
            if p.name != "self"
        }
        for cls in STEPS.values()
    },
}
