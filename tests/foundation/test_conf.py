"""Every YAML file under ``conf/`` composes, and every component config in it builds."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from sensorbot.declared_defaults import load_option
from sensorbot.registry import EXPERIMENT, REGISTRIES, ConfigError, build

CONF = Path(__file__).resolve().parents[2] / "conf"

# Config group -> registry kind of the component that a group file names with `name:`.
GROUP_KIND = {
    "dataset": "dataset",
    "feature": "feature",
    "classifier": "classifier",
    "evaluator": "evaluator",
    "robot": "robot_model",
    "calibration": "calibration",
    "registration": "registration",
    "device": "device",
    "analysis": "analysis",
    "plot": "plot",
}

EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
GROUP_FILES = sorted(p for p in CONF.glob("*/*.yaml") if p.parent.name != "experiment")


def test_there_is_something_to_check() -> None:
    assert "raman_baseline" in EXPERIMENTS
    assert any(p.parent.name == "classifier" for p in GROUP_FILES)


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_composes_and_its_task_and_components_build(experiment: str) -> None:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[f"experiment={experiment}"])
    assert cfg.task.name in EXPERIMENT
    missing = [k for k in cfg.task if OmegaConf.is_missing(cfg.task, k)]
    if missing:
        with pytest.raises(ConfigError, match=rf"task.*{missing[0]}: no value given .*set task\.{missing[0]}="):
            build(EXPERIMENT, cfg.task, where="task", source=f"conf/experiment/{experiment}.yaml")
        return
    if experiment == "guidance_replay":
        # Its defaults name no recording: building says what to set instead of failing later.
        with pytest.raises(ConfigError, match=r"set exactly one of task\.session=.* or task\.run_id="):
            build(EXPERIMENT, cfg.task, where="task", source=f"conf/experiment/{experiment}.yaml")
        return
    build(EXPERIMENT, cfg.task, where="task", source=f"conf/experiment/{experiment}.yaml")
    for group, kind in GROUP_KIND.items():
        node = cfg.get(group)
        if node is not None and OmegaConf.is_dict(node) and "name" in node:
            build(REGISTRIES[kind], node, where=group)


@pytest.mark.parametrize("path", GROUP_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_group_file_is_yaml_and_its_component_builds(path: Path) -> None:
    node = load_option(path) if path.read_text().strip() else None
    assert node is None or isinstance(node, dict), f"{path}: top level must be a mapping"
    kind = GROUP_KIND.get(path.parent.name)
    source = str(path.relative_to(CONF.parent))
    if node and "???" in node.values():
        pytest.skip(f"{source} has mandatory values (???) that the command line supplies")
    if kind and node and "name" in node:
        build(REGISTRIES[kind], node, where=path.parent.name, source=source)
    if path.parent.name == "preprocess" and node:
        for i, step in enumerate(node.get("steps") or []):
            build(REGISTRIES["preprocess"], step, where=f"preprocess.steps[{i}]", source=source)
