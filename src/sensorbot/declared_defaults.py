"""Every built-in component's declared parameters as Hydra configs, so YAML files state only what differs
from the defaults.

A config file starts from its component's declared defaults with one entry in its defaults list, before
``_self_``: a group option such as ``conf/classifier/svm.yaml`` lists ``/declared/classifier/svm@_here_``
(wherever the option is placed, ``@devices.arm`` included), an experiment file lists
``/declared/experiment/<name>@task``. The node then holds every parameter of the component — read from
the registry index, so nothing is imported — and the file replaces only what differs. Because every
parameter is in the composed config, ``key=value`` works on the command line without ``+``, ``--cfg job``
shows every value the run uses and the run's MLflow params record them all. A parameter without a default
is ``???``, which the pre-run check reports as "no value given".

Hydra reads these configs from :class:`DeclaredDefaultsSource` (scheme ``sensorbot-declared://``), which
the sensorbot search-path plugin adds. It builds each config when Hydra asks for it: putting them all
into Hydra's config store instead would cost a copy of every one of them each time Hydra opens its
config repository (over a hundred times for ``--help``).
"""

from __future__ import annotations

import ast
import json
from functools import cache
from pathlib import Path
from typing import Any

from hydra.core.object_type import ObjectType
from hydra.plugins.config_source import ConfigLoadError, ConfigResult, ConfigSource
from omegaconf import OmegaConf

from sensorbot.paths import PACKAGE_DIR

GROUP = "declared"
SCHEME = "sensorbot-declared"


@cache
def _index() -> dict[str, dict[str, list[dict[str, Any]]]]:
    # read beside the registry, not through it: importing sensorbot.registry (pydantic) would cost every
    # Hydra app in the environment about 0.16 s, since Hydra loads this source's plugin in each of them
    index = json.loads((PACKAGE_DIR / "registry" / "index.json").read_text())
    return {kind: {name: entry["parameters"] for name, entry in entries.items()} for kind, entries in index.items()}


def declared_defaults(kind: str, name: str) -> dict[str, Any]:
    """``{parameter: default}`` of the indexed component ``kind/name``; ``???`` (Hydra's missing value) where
    it has none."""
    return {p["name"]: ast.literal_eval(p["default"]) if "default" in p else "???" for p in _index()[kind][name]}


class DeclaredDefaultsSource(ConfigSource):
    """The config group ``declared/<kind>``: one config per indexed component, its declared defaults.

    The group is not listed at the top level, so ``--help`` and tab completion do not offer it as a choice.
    """

    @staticmethod
    def scheme() -> str:
        return SCHEME

    def _parts(self, config_path: str) -> list[str]:
        return config_path.removesuffix(".yaml").strip("/").split("/")

    def _component(self, config_path: str) -> tuple[str, str] | None:
        parts = self._parts(config_path)
        if len(parts) == 3 and parts[0] == GROUP and parts[2] in _index().get(parts[1], {}):
            return parts[1], parts[2]
        return None

    def load_config(self, config_path: str) -> ConfigResult:
        component = self._component(config_path)
        if component is None:
            raise ConfigLoadError(f"Config not found : {config_path}")
        return ConfigResult(
            config=OmegaConf.create(declared_defaults(*component)),
            path=f"{SCHEME}://{GROUP}/{component[0]}",
            provider=self.provider,
            header={"package": None},
        )

    def available(self) -> bool:
        return True

    def is_group(self, config_path: str) -> bool:
        parts = self._parts(config_path)
        return parts == [GROUP] or (len(parts) == 2 and parts[0] == GROUP and parts[1] in _index())

    def is_config(self, config_path: str) -> bool:
        return self._component(config_path) is not None

    def list(self, config_path: str, results_filter: ObjectType | None) -> list[str]:
        parts = self._parts(config_path)
        if parts == [GROUP] and results_filter != ObjectType.CONFIG:
            return sorted(_index())
        if len(parts) == 2 and parts[0] == GROUP and results_filter != ObjectType.GROUP:
            return sorted(_index().get(parts[1], {}))
        return []


def load_option(path: str | Path) -> dict[str, Any]:
    """One group option file as Hydra composes it: its component's declared defaults, then the file's values.

    For code that reads a single option (a benchmark, a test) without composing a whole config. A file may
    have no defaults list or only its ``/declared/<kind>/<name>@_here_`` entry (with ``_self_``).
    """
    node = OmegaConf.to_container(OmegaConf.load(path))
    if not isinstance(node, dict):
        raise ValueError(f"{path}: not a mapping")
    entries = node.pop("defaults", [])
    merged: dict[str, Any] = {}
    for entry in entries:
        if entry == "_self_":
            continue
        target = str(entry).removesuffix("@_here_").strip("/").split("/")
        if len(target) != 3 or target[0] != GROUP or not str(entry).endswith("@_here_"):
            raise ValueError(f"{path}: defaults entry {entry!r} is not /{GROUP}/<kind>/<name>@_here_")
        merged |= declared_defaults(target[1], target[2])
    return merged | node
