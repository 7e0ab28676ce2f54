"""The layers of docs/architecture.md: domain packages never reach up into the experiments or tracking layer."""

from __future__ import annotations

import ast
from importlib.resources import files
from pathlib import Path

import pytest

DOMAIN = ("spectra", "calibration", "kinematics", "guidance", "devices")
UPPER = ("sensorbot.experiments", "sensorbot.tracking", "sensorbot.app", "sensorbot.cli")


ROOT = Path(str(files("sensorbot")))


def domain_modules() -> list[Path]:
    return sorted(path for package in DOMAIN for path in (ROOT / package).rglob("*.py"))


def imported_names(tree: ast.AST) -> list[tuple[int, str]]:
    """Every module an import statement names, anywhere in the module (also inside functions and TYPE_CHECKING)."""
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append((node.lineno, node.module))
    return names


def test_domain_packages_are_found() -> None:
    assert {path.relative_to(ROOT).parts[0] for path in domain_modules()} == set(DOMAIN)
    assert len(domain_modules()) > 50


@pytest.mark.parametrize("path", domain_modules(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_domain_module_imports_nothing_from_experiments_or_tracking(path: Path) -> None:
    tree = ast.parse(path.read_text(), str(path))
    upward = [f"line {line}: {name}" for line, name in imported_names(tree) if name.startswith(UPPER)]
    assert not upward, f"{path} reaches into an upper layer: {upward}"


@pytest.mark.parametrize("path", domain_modules(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_domain_functions_take_no_run_context(path: Path) -> None:
    tree = ast.parse(path.read_text(), str(path))
    taking = [
        f"line {node.lineno}: {node.name}"
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and any(arg.arg == "ctx" for arg in [*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs])
    ]
    assert not taking, f"{path}: functions that take the run context: {taking}"


def test_the_checks_see_an_upward_import() -> None:
    tree = ast.parse("def f(ctx):\n    from sensorbot.experiments.base import RunContext\n")
    assert [name for _, name in imported_names(tree) if name.startswith(UPPER)] == ["sensorbot.experiments.base"]
