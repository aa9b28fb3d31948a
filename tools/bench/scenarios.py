"""Built-in bench scenarios (package data under ``tools/scenarios``) and scenario files."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from firmware.config_loader import load_config, parse_config
from firmware.errors import ConfigError
from tools.bench.scenario_schema import ScenarioConfig

SCENARIO_PACKAGE = "tools.scenarios"


def scenario_names() -> list[str]:
    folder = resources.files("tools").joinpath("scenarios")
    return sorted(item.name.removesuffix(".yaml") for item in folder.iterdir()
                  if item.name.endswith(".yaml"))


def load_scenario(name: str) -> ScenarioConfig:
    """A built-in scenario by name (``seed``, ``vineyard``, ``maize``, ``left-only``)."""
    names = scenario_names()
    if name not in names:
        raise ConfigError(f"scenario {name!r} does not exist (built-in: {', '.join(names)})")
    text = resources.files("tools").joinpath("scenarios", f"{name}.yaml").read_text("utf-8")
    return parse_config(text, ScenarioConfig, source=f"scenario {name}")


def load_scenario_file(path: str | Path) -> ScenarioConfig:
    return load_config(path, ScenarioConfig)
