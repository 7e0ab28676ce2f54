"""Every built-in experiment's declared task parameters as Hydra configs, so experiment files state only
what differs from the defaults.

An experiment file lists ``/task_defaults/<experiment>@task`` in its defaults list (before ``_self_``):
its ``task`` node then starts from the declared parameters of that experiment — read from the registry
index, so nothing is imported — and the file's own ``task:`` block replaces only what differs. Every
parameter is in the composed config, so ``task.<key>=value`` works on the command line without ``+``,
``--cfg job`` shows every value the run uses and the run's MLflow params record them all. A parameter
without a default is ``???``, which the pre-run check reports as "no value given".

Hydra reads these configs from :class:`TaskDefaultsSource` (scheme ``sensorbot-defaults://``), which
the sensorbot search-path plugin adds. It builds each config when Hydra asks for it: putting them all
into Hydra's config store instead would cost a copy of every one of them each time Hydra opens its
config repository (over a hundred times for ``--help``).
"""

from __future__ import annotations

import ast
import json
from functools import cache
from importlib.resources import files
from typing import Any

from hydra.core.object_type import ObjectType
from hydra.plugins.config_source import ConfigLoadError, ConfigResult, ConfigSource
from omegaconf import OmegaConf

GROUP = "task_defaults"
SCHEME = "sensorbot-defaults"


@cache
def _experiments() -> dict[str, list[dict[str, Any]]]:
    index = json.loads(files("sensorbot.registry").joinpath("index.json").read_text())
    return {name: entry["parameters"] for name, entry in index.get("experiment", {}).items()}


def task_defaults(name: str) -> dict[str, Any]:
    """``{parameter: default}`` of indexed experiment ``name``; ``???`` (Hydra's missing value) where there is none."""
    return {p["name"]: ast.literal_eval(p["default"]) if "default" in p else "???" for p in _experiments()[name]}


class TaskDefaultsSource(ConfigSource):
    """The config group ``task_defaults``: one config per indexed experiment, its declared task defaults.

    The group is not listed at the top level, so ``--help`` and tab completion do not offer it as a choice.
    """

    @staticmethod
    def scheme() -> str:
        return SCHEME

    def _name(self, config_path: str) -> str | None:
        group, _, name = config_path.removesuffix(".yaml").partition("/")
        return name if group == GROUP and name in _experiments() else None

    def load_config(self, config_path: str) -> ConfigResult:
        name = self._name(config_path)
        if name is None:
            raise ConfigLoadError(f"Config not found : {config_path}")
        return ConfigResult(
            config=OmegaConf.create(task_defaults(name)),
            path=f"{SCHEME}://{GROUP}",
            provider=self.provider,
            header={"package": None},
        )

    def available(self) -> bool:
        return True

    def is_group(self, config_path: str) -> bool:
        return config_path.rstrip("/") == GROUP

    def is_config(self, config_path: str) -> bool:
        return self._name(config_path) is not None

    def list(self, config_path: str, results_filter: ObjectType | None) -> list[str]:
        if config_path.rstrip("/") != GROUP or results_filter == ObjectType.GROUP:
            return []
        return sorted(_experiments())
