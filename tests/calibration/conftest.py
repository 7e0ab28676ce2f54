"""Helpers: compose an experiment config with Hydra and run it through ``RunContext`` (no MLflow)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from sensorbot.kinematics.dh import DHRobot
from sensorbot.registry import EXPERIMENT, ROBOT_MODEL, build

REPO = Path(__file__).resolve().parents[2]
CONF = REPO / "conf"


def load_robot(name: str) -> DHRobot:
    node = yaml.safe_load((CONF / "robot" / f"{name}.yaml").read_text())
    return build(ROBOT_MODEL, node, source=f"conf/robot/{name}.yaml").robot


def compose_and_run(tmp_path: Path, *overrides: str) -> tuple[dict[str, float], Path]:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sensorbot.experiments.base import RunContext

    with initialize_config_dir(str(CONF), version_base=None):
        cfg = compose("config", overrides=list(overrides), return_hydra_config=True)
    choices = dict(cfg.hydra.runtime.choices)
    OmegaConf.set_struct(cfg, False)
    cfg.pop("hydra")
    ctx = RunContext(cfg=cfg, output_dir=tmp_path, choices=choices, conf_dirs=(CONF,))
    experiment = build(EXPERIMENT, ctx.node("task"), where="task", source=ctx.source_of("task"))
    return experiment.run(ctx), tmp_path


@pytest.fixture
def run_experiment(tmp_path: Path) -> Callable[..., tuple[dict[str, Any], Path]]:
    return lambda *overrides: compose_and_run(tmp_path, *overrides)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
