"""Checks before Hydra runs anything: every job of a sweep, and Hydra's own errors as one-line messages.

A sweep checks every job's composed config (:func:`sensorbot.validation.check_config`) before the first
job starts, so one invalid job leaves nothing in the store and the message names that job's overrides.
Hydra's composition errors ("not in struct", an unknown group option, a malformed override) come out
as sensorbot's one-line message with the close matches instead of Hydra's multi-line report.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from sensorbot.paths import CONF_DIR
from sensorbot.registry import ConfigError
from sensorbot.registry.core import close_matches
from sensorbot.validation import Sources, check_config

CONFIG_NAME = "config"


_ADD_VALUE = re.compile(r"^\+(?!\+)(?!hydra[.:/])([A-Za-z_][\w]*(?:\.[\w]+)+)=")


def plus_sets(overrides: Sequence[str]) -> list[str]:
    """``+a.b=v`` as ``++a.b=v`` (set it, adding it where absent), other arguments as they are.

    Before the config held every declared parameter, a key an experiment file did not list needed Hydra's
    ``+``; it is now always there, where Hydra's ``+`` refuses it ("an item is already at"). Command lines
    written then keep working. Group additions (``+group=option``) and ``hydra.`` settings are untouched.
    """
    return [_ADD_VALUE.sub(r"++\1=", o) for o in overrides]


def sweep_jobs(overrides: Sequence[str]) -> list[list[str]]:
    """The override list of every job the basic sweeper would launch (sweep syntax and globs expanded).

    Overrides that only an optimising sweeper can expand (``interval(...)``, ``tag(...)``) are dropped:
    those jobs are checked when each starts.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser

    with _initialized():
        parser = OverridesParser.create(config_loader=GlobalHydra.instance().config_loader())
        parsed = parser.parse_overrides(list(overrides))
        expandable = [o for o in parsed if not o.is_sweep_override() or o.is_discrete_sweep()]
        if not expandable:
            return [[]]
        batches = BasicSweeper.split_arguments(expandable, None)
    return [list(job) for batch in batches for job in batch]


def _initialized() -> Any:
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        return contextlib.nullcontext()
    return initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="sensorbot")


def compose(overrides: Sequence[str], config_name: str = CONFIG_NAME) -> DictConfig:
    """The config the app would receive for ``overrides`` (with the ``hydra`` node, for the choices)."""
    from hydra import compose as hydra_compose

    with _initialized():
        return hydra_compose(config_name=config_name, overrides=list(overrides), return_hydra_config=True)


def sources_of(cfg: DictConfig, overrides: Sequence[str] = ()) -> Sources:
    """Where each node came from, as :class:`Sources`, from a composed config's ``hydra`` node."""
    runtime = cfg.hydra.runtime
    choices = {k: v for k, v in OmegaConf.to_container(runtime.choices).items() if v is not None and "hydra" not in k}
    dirs = tuple(
        Path(s.path)
        for s in runtime.config_sources
        if s.provider in ("main", "command-line", "sensorbot.conf") and s.schema == "file"
    )
    return Sources(choices, dirs or (CONF_DIR,), tuple(overrides))


def check_overrides(overrides: Sequence[str], multirun: bool) -> int:
    """Compose and check every job of ``overrides``; returns the number of jobs. Raises :class:`ConfigError`."""
    with _initialized():
        try:
            return _check_jobs(overrides, multirun)
        except (HydraException, OmegaConfBaseException) as exc:
            raise ConfigError(hydra_message(exc, overrides)) from None


def _check_jobs(overrides: Sequence[str], multirun: bool) -> int:
    jobs = sweep_jobs(overrides) if multirun else [list(overrides)]
    swept = {o.split("=", 1)[0] for o in overrides if "," in o.split("=", 1)[-1] or "(" in o.split("=", 1)[-1]}
    for number, job in enumerate(jobs):
        label = " ".join(o for o in job if o.split("=", 1)[0] in swept) or " ".join(job)
        try:
            cfg = compose(job)
            check_config(without_hydra(cfg), sources_of(cfg, job))
        except ConfigError as exc:
            if not multirun:
                raise
            raise ConfigError(f"sweep job {number} of {len(jobs)} ({label}): {exc}") from None
        except (HydraException, OmegaConfBaseException) as exc:
            message = hydra_message(exc, job)
            if not multirun:
                raise ConfigError(message) from None
            raise ConfigError(f"sweep job {number} of {len(jobs)} ({label}): {message}") from None
    return len(jobs)


def without_hydra(cfg: DictConfig) -> DictConfig:
    """The composed config without its ``hydra`` node, as the task function sees it."""
    return OmegaConf.masked_copy(cfg, [str(k) for k in cfg if k != "hydra"])


_NOT_IN_STRUCT = re.compile(r"Could not override '([^']+)'")
_MISSING_OPTION = re.compile(r"Could not find '([^']+)/([^']+)'")
_AVAILABLE = re.compile(r"Available options in '([^']+)':\s*\n((?:\s+\S+\n?)+)")
_MISSING_PRIMARY = re.compile(r"Cannot find primary config '([^']+)'")
_FULL_KEY = re.compile(r"full_key: (\S+)")


def hydra_message(exc: BaseException, overrides: Sequence[str]) -> str:
    """One line for a Hydra composition or override error, naming the key/option and the close matches."""
    text = str(exc)
    cause = exc.__cause__
    full = f"{text}\n{cause}" if cause is not None else text
    match = _NOT_IN_STRUCT.search(full)
    if match and "not in struct" in full:
        deeper = _FULL_KEY.search(full)
        if deeper and deeper.group(1).startswith(match.group(1) + "."):
            return _dict_merge_refused(match.group(1), deeper.group(1), overrides)
        return _unknown_key(match.group(1), overrides)
    match = _MISSING_OPTION.search(full)
    if match:
        group, option = match.group(1), match.group(2)
        available = _AVAILABLE.search(full)
        options = available.group(2).split() if available else []
        return (
            f"{group}={option}: no option {option!r} in config group {group!r}.{close_matches(option, options)} "
            f"Options: {', '.join(options) or '(none)'}."
        )
    lines = [line.strip() for line in full.splitlines() if line.strip()]
    return " ".join(lines[:2]) if lines else type(exc).__name__


def _other_overrides(key: str, argv: Sequence[str]) -> list[str]:
    """The overrides in ``argv`` (not its flags such as ``--cfg job``) other than those of ``key``."""
    overrides = [a for a in argv if "=" in a and not a.startswith("-")]
    return [o for o in overrides if o.split("=", 1)[0].lstrip("+~") != key]


def _dict_merge_refused(key: str, full_key: str, overrides: Sequence[str]) -> str:
    """``key={...}`` merges into the dict the config already holds there, which may not gain keys."""
    others = _other_overrides(key, overrides)
    try:
        cfg = compose(others)
        place = f" (in {sources_of(cfg).of(key)})"
        held = OmegaConf.to_container(OmegaConf.select(cfg, key))
    except Exception:  # noqa: BLE001 - the message is still useful without where the dict comes from
        place, held = "", "a dict"
    return (
        f"{key}: the value given is merged into {held}, which{place} has no key {full_key[len(key) + 1 :]!r}; "
        f"to replace the dict, give '~{key}' '+{key}=...'"
    )


def _unknown_key(key: str, overrides: Sequence[str]) -> str:
    parent, _, leaf = key.rpartition(".")
    others = _other_overrides(key, overrides)
    try:
        cfg = compose(others)
    except Exception:  # noqa: BLE001 - the message is still useful without the close matches
        return f"{key}: no such key in the composed config."
    node = OmegaConf.select(cfg, parent) if parent else cfg
    keys = [str(k) for k in node] if isinstance(node, DictConfig) else []
    keys = [k for k in keys if k != "hydra"]
    place = sources_of(cfg).of(key) if parent else "conf/config.yaml"
    return (
        f"{key}: {parent or 'the config'} (in {place}) has no key {leaf!r}.{close_matches(leaf, keys)} "
        f"Its keys: {', '.join(keys)}."
    )
