"""The registry index: every built-in component's module, summary and typed parameters, without importing it.

Listing, validating and checking a config must not import torch, mlflow or scikit-learn (they take seconds
to import; a sweep of short jobs pays that per job). So the registry answers "which components exist, what
do they take" from ``index.json``, generated from the code by ``python -m sensorbot.registry.index``, and
imports a component's module only when the component is built. A test regenerates the index and fails
when it differs from the file, so the two cannot drift apart.

Annotations are stored as Python expressions over builtins and :mod:`typing` and defaults as literals;
generation refuses a component whose annotation or default does not round-trip, so that what the index
says is exactly what the signature says.
"""

from __future__ import annotations

import argparse
import ast
import builtins
import collections.abc
import importlib
import inspect
import json
import pkgutil
import re
import sys
import typing
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any

from sensorbot.registry import declare

INDEX_FILE = "index.json"

_NAMESPACE: dict[str, Any] = {
    **vars(builtins),
    **{name: getattr(declare, name) for name in declare.MARKERS},
    **{name: getattr(typing, name) for name in typing.__all__},
    "typing": typing,
    "collections": collections,
    "NoneType": type(None),
}


def annotation_text(annotation: Any) -> str:
    """``annotation`` as an expression that :func:`parse_annotation` turns back into it."""
    if annotation is inspect.Parameter.empty or annotation is Any:
        return "Any"
    if annotation is type(None):
        return "None"
    if isinstance(annotation, type):
        if annotation.__module__ == "builtins":
            return annotation.__name__
        return f"{annotation.__module__}.{annotation.__qualname__}"
    return repr(annotation)


def parse_annotation(text: str) -> Any:
    """The annotation an index entry describes (an expression over builtins and :mod:`typing`)."""
    return _evaluate(text)


@cache
def _evaluate(text: str) -> Any:
    namespace = dict(_NAMESPACE)
    # A component's own settings class (``pkg.module.Class``): its module is imported only when needed.
    code = re.sub(r"'[^']*'|\"[^\"]*\"", "''", text)  # a unit or description in quotes names no module
    for dotted in re.findall(r"\b(?!typing\.|collections\.)([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)", code):
        parts = dotted.split(".")
        for end in range(len(parts) - 1, 0, -1):
            try:
                importlib.import_module(".".join(parts[:end]))
                break
            except ImportError:
                continue
        namespace.setdefault(parts[0], importlib.import_module(parts[0]))
    return eval(text, namespace)  # noqa: S307 - the index is our own generated package file


def _entry(cls: type, module: str) -> dict[str, Any]:
    from sensorbot.registry.core import signature_parameters

    parameters = []
    for p in signature_parameters(cls):
        if isinstance(p.annotation, str):
            raise TypeError(
                f"{cls.__module__}.{cls.__qualname__}: the annotation of parameter {p.name!r} ({p.annotation!r}) "
                "does not resolve (a name its module does not import?); the registry index cannot describe it"
            )
        text = annotation_text(p.annotation)
        try:
            same = parse_annotation(text) == (Any if p.annotation is inspect.Parameter.empty else p.annotation)
        except (NameError, SyntaxError, TypeError):
            same = False
        if not same:
            raise TypeError(
                f"{cls.__module__}.{cls.__qualname__}: the annotation of parameter {p.name!r} ({p.annotation!r}) "
                "is not an expression over builtins and typing; the registry index cannot describe it"
            )
        item: dict[str, Any] = {"name": p.name, "type": text}
        if not p.required:
            literal = repr(p.default)
            try:
                same = ast.literal_eval(literal) == p.default
            except (ValueError, SyntaxError):
                same = False
            if not same:
                raise TypeError(
                    f"{cls.__module__}.{cls.__qualname__}: the default of parameter {p.name!r} ({literal}) is not a "
                    "Python literal; the registry index cannot describe it"
                )
            item["default"] = literal
        parameters.append(item)
    doc = inspect.getdoc(cls) or ""
    entry: dict[str, Any] = {
        "module": module,
        "summary": doc.strip().splitlines()[0] if doc.strip() else "",
        "parameters": parameters,
    }
    nodes = getattr(cls, "nodes", None)
    if nodes is not None:
        entry["nodes"] = dict(nodes)
    return entry


def generate() -> dict[str, dict[str, dict[str, Any]]]:
    """Import every built-in component module and describe what each registers (run in a fresh process)."""
    from sensorbot.registry import REGISTRIES
    from sensorbot.registry.builtin_modules import MODULES

    index: dict[str, dict[str, dict[str, Any]]] = {kind: {} for kind in REGISTRIES}
    seen: set[tuple[str, str]] = set()

    def collect(module: str) -> None:
        importlib.import_module(module)
        for kind, registry in REGISTRIES.items():
            for name, cls in registry.loaded().items():
                if (kind, name) not in seen:
                    seen.add((kind, name))
                    index[kind][name] = _entry(cls, cls.__module__)

    for package in MODULES:
        collect(package)
        root = importlib.import_module(package)
        for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
            if not info.name.rsplit(".", 1)[-1].startswith("_"):
                collect(info.name)
    return {kind: dict(sorted(entries.items())) for kind, entries in index.items()}


@cache
def load() -> dict[str, dict[str, dict[str, Any]]]:
    """The shipped index (``sensorbot/registry/index.json``)."""
    return json.loads(files("sensorbot.registry").joinpath(INDEX_FILE).read_text())


def render(index: dict[str, Any]) -> str:
    return json.dumps(index, indent=1, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sensorbot.registry.index", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if index.json differs from the code")
    args = parser.parse_args(argv)
    text = render(generate())
    target = Path(__file__).with_name(INDEX_FILE)
    if args.check:
        if not target.exists() or target.read_text() != text:
            print(
                f"{target} is out of date with the registered components; regenerate it with "
                "python -m sensorbot.registry.index",
                file=sys.stderr,
            )
            raise SystemExit(1)
        return
    target.write_text(text)
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
