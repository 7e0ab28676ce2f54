"""Hydra search-path plugin: adds the conf folders that installed lab packages declare.

A lab package declares its conf folder in the entry-point group ``sensorbot.conf``; the entry point
names an importable package whose directory holds group folders (``robot/``, ``preprocess/``, ...):

    [project.entry-points."sensorbot.conf"]
    my_lab = "my_lab.conf"

Unlike ``hydra.searchpath`` on the command line, a plugin-added folder is visible to ``glob(*)``
sweeps (Hydra issue 1942). A lab option named like a built-in one would shadow it silently, so that
is refused with an error naming the package and the file.

The plugin also adds the components' declared defaults (:mod:`sensorbot.declared_defaults`),
so that every config file can start its node from them.
"""

from __future__ import annotations

import importlib.util
from importlib.metadata import entry_points
from pathlib import Path

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin

from sensorbot.declared_defaults import SCHEME, DeclaredDefaultsSource
from sensorbot.paths import CONF_DIR

ENTRY_POINT_GROUP = "sensorbot.conf"
BUILTIN_CONF = CONF_DIR


class LabConfCollision(RuntimeError):
    """A lab package's config would shadow a built-in config of the same group and name."""


def lab_conf_dirs() -> list[tuple[str, Path]]:
    """``(entry point name, folder)`` for every installed lab conf folder."""
    found = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            spec = importlib.util.find_spec(ep.value)
        except ModuleNotFoundError:
            spec = None
        if spec is None or not spec.submodule_search_locations:
            raise LabConfCollision(
                f"entry point {ep.name!r} in group {ENTRY_POINT_GROUP!r} names {ep.value!r}, which is not an "
                "importable package holding a conf folder"
            )
        found.append((ep.name, Path(next(iter(spec.submodule_search_locations)))))
    return found


def check_no_shadowing(name: str, folder: Path, builtin: Path = BUILTIN_CONF) -> None:
    for path in sorted(folder.glob("*/*.yaml")):
        rel = path.relative_to(folder)
        if (builtin / rel).exists():
            raise LabConfCollision(
                f"lab package {name!r}: {path} would shadow sensorbot's built-in config {rel}; rename the lab option"
            )


__all__ = ["LabConfCollision", "SensorbotSearchPathPlugin", "DeclaredDefaultsSource"]


class SensorbotSearchPathPlugin(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        search_path.append(provider="sensorbot", path=f"{SCHEME}://")
        for name, folder in lab_conf_dirs():
            check_no_shadowing(name, folder)
            search_path.append(provider="sensorbot.conf", path=f"file://{folder}")
