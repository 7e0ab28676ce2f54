"""Declared parameters: a component's parameters are the annotated fields of its class, checked in one place.

A class decorated with :func:`declared` is a keyword-only dataclass whose fields are its parameters
(the constructor's keywords, which scikit-learn's ``get_params``/``clone`` read). Each field carries its
type and, through :data:`typing.Annotated`, its constraints — ``annotated_types``' :class:`Ge`,
:class:`Gt`, :class:`Le`, :class:`Lt` (pydantic enforces them) — its :class:`Unit` and a :class:`Doc`
line. That one declaration is

- what the registry index records, so a config is checked (types and ranges) before a run starts and
  ``sensorbot-list`` prints constraints and units without importing the component;
- what the constructor checks when the component is built in Python, and what ``set_params`` checks
  again when scikit-learn or a search changes a parameter later;
- completed by the class's ``check_relations()`` for what one field cannot say (``polyorder < window``),
  run after the fields are checked.

A group of parameters that several components share (the selection of spectra, the settings of a
device link) is declared once as a ``@declared`` class and inherited.

A declared subclass of a library estimator (``KNNClassifier(KNeighborsClassifier)``) declares the
parameters it exposes; the base's other constructor parameters keep the library's defaults, which the
base's methods read from the class.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from functools import cache
from typing import Any, TypeVar

from annotated_types import Ge, Gt, Le, Lt
from pydantic import ConfigDict, TypeAdapter, ValidationError

MARKERS = ("Doc", "Ge", "Gt", "Le", "Lt", "Unit")
"""The names an annotation of a declared parameter may use, and the registry index writes and reads."""

__all__ = [*MARKERS, "check_declared", "declared", "describe_annotation"]

T = TypeVar("T")

_LENIENT = ConfigDict(arbitrary_types_allowed=True, strict=False)
_BOUNDS = ((Ge, "ge", ">="), (Gt, "gt", ">"), (Le, "le", "<="), (Lt, "lt", "<"))


class _Label:
    """A text attached to a parameter's annotation; a plain value object (pydantic inspects dataclasses)."""

    __slots__ = ("_text",)
    field = "text"

    def __init__(self, text: str) -> None:
        self._text = text

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.field}={self._text!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other._text == self._text  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._text))


class Unit(_Label):
    """The unit of a numeric parameter (``Unit("mm")``), shown by ``sensorbot-list``."""

    field = "symbol"

    def __init__(self, symbol: str) -> None:
        super().__init__(symbol)

    @property
    def symbol(self) -> str:
        return self._text


class Doc(_Label):
    """One line saying what a parameter means, shown by ``sensorbot-list``."""

    @property
    def text(self) -> str:
        return self._text


def declared(cls: type[T] | None = None, *, value: bool = False) -> Any:
    """Make ``cls`` a keyword-only dataclass whose fields are checked on construction and on ``set_params``.

    ``@declared(value=True)``: a frozen value object compared and printed by its fields (settings shared
    by several components), instead of a component that keeps its base class's equality and printing.
    """
    if cls is None:
        return lambda c: declared(c, value=value)
    if "__init__" in cls.__dict__ or "__post_init__" in cls.__dict__:
        raise TypeError(f"{cls.__qualname__}: a declared component has no hand-written __init__/__post_init__")
    cls.__post_init__ = check_declared  # type: ignore[attr-defined]
    _fix_library_parameters(cls)
    if value:
        return dataclasses.dataclass(kw_only=True, frozen=True)(cls)
    # eq/repr stay the base class's: scikit-learn estimators print and compare by their own rules
    cls = dataclasses.dataclass(kw_only=True, eq=False, repr=False)(cls)
    set_params = getattr(cls, "set_params", None)
    # a declared base already checks after set_params; wrapping again would check twice per call
    if set_params is not None and not getattr(set_params, "checks_declared", False):

        def checked_set_params(self: Any, **params: Any) -> Any:
            result = set_params(self, **params)
            check_declared(self)
            return result

        checked_set_params.__doc__ = set_params.__doc__
        checked_set_params.checks_declared = True  # type: ignore[attr-defined]
        cls.set_params = checked_set_params  # type: ignore[attr-defined]
    return cls


def _fix_library_parameters(cls: type) -> None:
    """Give ``cls`` the defaults of the constructor parameters of its non-declared bases that it does not declare."""
    own = set(getattr(cls, "__annotations__", {}))
    for base in cls.__mro__[1:]:
        init = base.__dict__.get("__init__")
        if init is None or base is object or dataclasses.is_dataclass(base):
            continue
        for parameter in inspect.signature(init).parameters.values():
            if parameter.default is not inspect.Parameter.empty and parameter.name not in own:
                if not hasattr(cls, parameter.name):
                    setattr(cls, parameter.name, parameter.default)


@cache
def _adapters(cls: type) -> dict[str, tuple[Any, TypeAdapter]]:
    hints = typing.get_type_hints(cls, include_extras=True)
    return {f.name: (hints[f.name], TypeAdapter(hints[f.name], config=_LENIENT)) for f in dataclasses.fields(cls)}


def check_declared(component: Any) -> None:
    """Check every declared field of ``component`` against its annotation, then its ``check_relations()``.

    Values are checked, never replaced: scikit-learn's ``clone`` requires the very objects it passed in.
    """
    for name, (annotation, adapter) in _adapters(type(component)).items():
        value = getattr(component, name)
        try:
            adapter.validate_python(value)
        except ValidationError as exc:
            raise ValueError(
                f"{name}: {value!r} is not a valid {describe_annotation(annotation)} ({exc.errors()[0]['msg']})"
            ) from None
    relations = getattr(component, "check_relations", None)
    if relations is not None:
        relations()


def describe_annotation(annotation: Any, base_name: str | None = None) -> str:
    """``int >= 3, points (window length)``: the type, its bounds, unit and description, for people."""
    if typing.get_origin(annotation) is not typing.Annotated:
        return base_name or _type_text(annotation)
    inner, *metadata = typing.get_args(annotation)
    parts = [base_name or _type_text(inner)]
    bounds = [f"{symbol} {getattr(m, attr)}" for m in metadata for kind, attr, symbol in _BOUNDS if isinstance(m, kind)]
    if bounds:
        parts[0] += " " + " and ".join(bounds)
    parts += [m.symbol for m in metadata if isinstance(m, Unit)]
    text = ", ".join(parts)
    docs = [m.text for m in metadata if isinstance(m, Doc)]
    return f"{text} ({docs[0]})" if docs else text


def _type_text(annotation: Any) -> str:
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")
