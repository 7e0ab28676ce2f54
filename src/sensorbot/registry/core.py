"""The component registry: register, look up, validate and build components from config.

Every configurable part of sensorbot (a preprocessing step, a classifier, a robot model class, a
device driver, an experiment, ...) is a class registered under a name in the registry of its kind.
Configs name components by that name; :func:`build` validates the remaining keys against the
class's typed ``__init__`` signature before constructing it, so a typo in YAML is a clear error and
never a silent default. Only registered classes can be built: a config cannot import code.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import logging
import re
import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Annotated, Any, TypeVar

from pydantic import ConfigDict, TypeAdapter, ValidationError

log = logging.getLogger(__name__)

T = TypeVar("T")

ENTRY_POINT_GROUP = "sensorbot.components"

_STRICTISH = ConfigDict(arbitrary_types_allowed=True, strict=False)

INPUT_PATH = Annotated[str, "input path"]
"""Annotation of a parameter naming an input file or folder that must exist; checked before a run
(absolute, or relative to the source checkout when there is one, else to the working directory)."""


class ConfigError(ValueError):
    """A user mistake in a config: names the place (file and key), the value and what was expected."""


@dataclass(frozen=True)
class Parameter:
    """One constructor parameter of a registered component, as shown by ``sensorbot-list``.

    A parameter read from the registry index carries its annotation as text (``annotation_text``) and
    evaluates it only when a value is validated, so that listing never imports a component's module.
    """

    name: str
    annotation_given: Any
    default: Any
    required: bool
    annotation_text: str | None = None

    @property
    def annotation(self) -> Any:
        if self.annotation_text is not None:
            from sensorbot.registry.index import parse_annotation

            return parse_annotation(self.annotation_text)
        return self.annotation_given

    @property
    def type_name(self) -> str:
        """The annotation for people: ``path`` for an input path; bounds, unit and description of a
        declared parameter (:mod:`sensorbot.registry.declare`) after its type."""
        from sensorbot.registry.declare import MARKERS, describe_annotation

        text = self.annotation_text
        if text is not None and not re.search(rf"\b(?:{'|'.join(MARKERS)})\(", text):
            return _plain(text)  # evaluating it could import the component's module (a settings class)
        annotation = self.annotation
        if annotation is inspect.Parameter.empty:
            return "any"
        if isinstance(annotation, type):
            return annotation.__name__
        if typing.get_origin(annotation) is Annotated and annotation != INPUT_PATH:
            from sensorbot.registry.index import annotation_text

            return describe_annotation(annotation, _plain(annotation_text(typing.get_args(annotation)[0])))
        return _plain(text or str(annotation))


def _plain(text: str) -> str:
    return re.sub(r"\b(?:typing|[a-z_]\w*(?:\.[a-z_]\w*)+)\.", "", text).replace("Annotated[str, 'input path']", "path")


def describe_place(where: str, source: str | None) -> str:
    """Human-readable location of a config node: ``key path (file)``."""
    return f"{where} (in {source})" if source else where


def close_matches(word: str, choices: list[str]) -> str:
    matches = difflib.get_close_matches(word, choices, n=3, cutoff=0.5)
    return f" Did you mean {', '.join(repr(m) for m in matches)}?" if matches else ""


class Registry:
    """Named components of one kind (e.g. ``classifier``).

    Use as a decorator: ``@CLASSIFIER.register("lda")``. Duplicate names are refused. Built-in
    components are known from the registry index (:mod:`sensorbot.registry.index`) and their module is
    imported only when one is built; third-party packages add components through the
    ``sensorbot.components`` entry-point group, imported when a name is not built in or when all names
    are listed.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, type] = {}

    def register(self, name: str) -> Callable[[type[T]], type[T]]:
        if not name or not name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"invalid {self.kind} component name {name!r}: use letters, digits, '_' or '-'")

        def decorator(cls: type[T]) -> type[T]:
            if name in self._items and self._items[name] is not cls:
                other = self._items[name]
                raise ValueError(
                    f"{self.kind} component {name!r} is already registered by "
                    f"{other.__module__}.{other.__qualname__}; refusing to shadow it with "
                    f"{cls.__module__}.{cls.__qualname__}"
                )
            self._items[name] = cls
            cls.registered_name = name  # type: ignore[attr-defined]
            return cls

        return decorator

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        # Process pools pickle functions of ``__main__`` by value; a copied registry would miss what the
        # worker registers, so a registry always unpickles as the worker's own registry of its kind.
        return _registry_of_kind, (self.kind,)

    def loaded(self) -> dict[str, type]:
        """The components registered so far in this process (imported modules only)."""
        return dict(self._items)

    def _indexed(self) -> dict[str, dict[str, Any]]:
        from sensorbot.registry import index

        return index.load().get(self.kind, {})

    def names(self) -> list[str]:
        _load_plugins()
        return sorted(set(self._indexed()) | set(self._items))

    def __contains__(self, name: object) -> bool:
        if name in self._items or name in self._indexed():
            return True
        _load_plugins()
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def check(self, name: Any, where: str = "name", source: str | None = None) -> None:
        """Refuse an unknown component name (with close matches) without importing anything heavy."""
        if not isinstance(name, str) or name not in self:
            available = self.names()
            raise ConfigError(
                f"{describe_place(where, source)}: unknown {self.kind} component {name!r}."
                f"{close_matches(str(name), available)} Available {self.kind} components: "
                f"{', '.join(available) or '(none)'}."
            )

    def get(self, name: str, where: str = "name", source: str | None = None) -> type:
        """The component class; imports its module if it is not loaded yet."""
        if name not in self._items:
            self.check(name, where, source)
            entry = self._indexed().get(name)
            if entry is not None:
                import importlib

                importlib.import_module(entry["module"])
        return self._items[name]

    def parameters(self, name: str) -> list[Parameter]:
        """The component's parameters, from the index for built-in ones (no import)."""
        entry = self._indexed().get(name)
        if entry is None:
            return signature_parameters(self.get(name))
        return index_parameters(entry)

    def summary(self, name: str) -> str:
        """First line of the component's docstring."""
        entry = self._indexed().get(name)
        if entry is not None:
            return entry["summary"]
        doc = inspect.getdoc(self.get(name)) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

    def entry(self, name: str) -> dict[str, Any] | None:
        """The index entry of a built-in component (``module``, ``summary``, ``parameters``, ``nodes``)."""
        return self._indexed().get(name)


def _registry_of_kind(kind: str) -> Registry:
    from sensorbot.registry import REGISTRIES

    return REGISTRIES[kind]


def index_parameters(entry: Mapping[str, Any]) -> list[Parameter]:
    import ast

    return [
        Parameter(
            name=p["name"],
            annotation_given=None,
            default=ast.literal_eval(p["default"]) if "default" in p else inspect.Parameter.empty,
            required="default" not in p,
            annotation_text=p["type"],
        )
        for p in entry["parameters"]
    ]


def signature_parameters(cls: type) -> list[Parameter]:
    """The keyword parameters of ``cls.__init__`` with resolved type hints."""
    sig = inspect.signature(cls.__init__)
    try:
        # a dataclass's fields resolve in the modules that declare them (a shared group may live elsewhere)
        hints = typing.get_type_hints(cls if dataclasses.is_dataclass(cls) else cls.__init__, include_extras=True)
    except Exception:  # noqa: BLE001 - unresolvable forward refs fall back to raw annotations
        hints = {}
    # a declared field's mutable default is a factory (dataclasses); its value is the default people see
    factories = {
        f.name: f.default_factory
        for f in (dataclasses.fields(cls) if dataclasses.is_dataclass(cls) else ())
        if f.default_factory is not dataclasses.MISSING
    }
    params = []
    for p in list(sig.parameters.values())[1:]:
        if p.kind in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD):
            continue
        default = factories[p.name]() if p.name in factories else p.default
        params.append(
            Parameter(
                name=p.name,
                annotation_given=hints.get(p.name, p.annotation),
                default=default,
                required=default is inspect.Parameter.empty,
            )
        )
    return params


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    return err["msg"]


Source = str | Callable[[str], str | None] | None
"""Where a config node came from: a file name, or a function of the key path giving it per key."""


def _source_at(source: Source, key: str) -> str | None:
    return source(key) if callable(source) else source


def validate_parameters(
    registry: Registry, name: str, params: Mapping[str, Any], where: str, source: Source
) -> dict[str, Any]:
    """Check ``params`` against the signature of component ``name``; return the coerced values."""
    registry.check(name, f"{where}.name", _source_at(source, f"{where}.name"))
    declared = {p.name: p for p in registry.parameters(name)}
    place = describe_place(where, _source_at(source, where))
    unknown = [k for k in params if k not in declared]
    if unknown:
        key = unknown[0]
        raise ConfigError(
            f"{place}: {registry.kind} component {name!r} has no parameter {key!r}."
            f"{close_matches(key, list(declared))} Its parameters: "
            f"{', '.join(declared) or '(none)'}."
        )
    missing = [p.name for p in declared.values() if p.required and p.name not in params]
    if missing:
        raise ConfigError(
            f"{place}: {registry.kind} component {name!r} needs parameter {missing[0]!r} "
            f"({declared[missing[0]].type_name}), which the config does not give."
        )
    values: dict[str, Any] = {}
    for key, value in params.items():
        p = declared[key]
        if value == "???":
            raise ConfigError(
                f"{place}.{key}: no value given (the config leaves it ???); set {where}.{key}=<{p.type_name}> "
                "on the command line."
            )
        if p.annotation is inspect.Parameter.empty or p.annotation is Any:
            values[key] = value
            continue
        try:
            values[key] = TypeAdapter(p.annotation, config=_STRICTISH).validate_python(value)
        except ValidationError as exc:
            raise ConfigError(
                f"{describe_place(f'{where}.{key}', _source_at(source, f'{where}.{key}'))}: {value!r} is not a valid "
                f"{p.type_name} for {registry.kind} "
                f"component {name!r} ({_first_error(exc)})."
            ) from None
    return values


def component_node(registry: Registry, cfg: Any, where: str, source: Source) -> tuple[str, dict[str, Any]]:
    """``(name, coerced parameters)`` of a component node, checked against the component's declaration.

    ``cfg`` is ``{"name": <registered name>, <param>: <value>, ...}`` or a bare name; nothing is imported
    for a built-in component (the registry index describes it).
    """
    here = _source_at(source, where)
    if isinstance(cfg, str):
        cfg = {"name": cfg}
    cfg = to_plain(cfg)
    if not isinstance(cfg, Mapping):
        raise ConfigError(
            f"{describe_place(where, here)}: expected a mapping with a 'name' key naming a "
            f"{registry.kind} component, got {cfg!r}."
        )
    if "_target_" in cfg:
        raise ConfigError(
            f"{describe_place(where, here)}: '_target_' is not allowed; sensorbot builds only "
            f"registered components. Use 'name:' with one of: {', '.join(registry.names())}."
        )
    if "name" not in cfg:
        raise ConfigError(
            f"{describe_place(where, here)}: missing 'name' naming a {registry.kind} component "
            f"(one of: {', '.join(registry.names())})."
        )
    name = cfg["name"]
    params = {k: v for k, v in cfg.items() if k != "name"}
    return name, validate_parameters(registry, name, params, where, source)


def build(
    registry: Registry,
    cfg: Mapping[str, Any] | str,
    where: str | None = None,
    source: Source = None,
    **extra: Any,
) -> Any:
    """Build a component from its config: ``{"name": <registered name>, <param>: <value>, ...}``.

    ``cfg`` may also be a bare name. ``where`` is the key path of the node (for error messages) and
    ``source`` the config file it came from. ``extra`` are keyword arguments supplied by the
    caller rather than the config (e.g. a wavenumber axis); they are not validated.
    """
    where = where or registry.kind
    name, values = component_node(registry, cfg, where, source)
    cls = registry.get(name)
    try:
        return cls(**values, **extra)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        place = describe_place(where, _source_at(source, where))
        raise ConfigError(f"{place}: {registry.kind} component {name!r}: {exc}") from exc


def to_plain(cfg: Any) -> Any:
    """OmegaConf containers to plain Python dicts/lists (resolved); anything else unchanged."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - omegaconf is a hard dependency
        return cfg
    if isinstance(cfg, DictConfig | ListConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


_plugins_loaded = False


def _load_plugins() -> None:
    """Import the ``sensorbot.components`` entry-point modules of installed packages, once."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as exc:
            raise ConfigError(
                f"entry point {ep.name!r} = {ep.value!r} in group {ENTRY_POINT_GROUP!r} "
                f"(package {ep.dist.name if ep.dist else '?'}) failed to load: {exc}"
            ) from exc


def import_submodules(package: str) -> None:
    """Import every module below ``package`` so that their ``@register`` decorators run.

    Subpackage ``__init__`` files call this, so adding a component module needs no edit elsewhere.
    Modules whose name starts with ``_`` are skipped.
    """
    import importlib
    import pkgutil

    root = importlib.import_module(package)
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            importlib.import_module(info.name)
