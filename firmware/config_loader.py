"""Load, validate and print configuration records (any tree of config dataclasses).

A file is refused as a whole before anything is opened: unknown keys, wrong types,
out-of-range values and unreadable YAML raise ``ConfigError`` with one message naming the
key path, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from firmware.config_schema import SECTION_DOCS, RuntimeConfig
from firmware.errors import ConfigError

ConfigT = TypeVar("ConfigT")


def load_config(path: str | Path, root: type[ConfigT] = RuntimeConfig) -> ConfigT:  # type: ignore[assignment]
    """Read a YAML file into ``root``; keys it does not set keep their defaults."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the configuration file: {error.strerror}") from error
    return parse_config(text, root, source=str(path))


def parse_config(text: str, root: type[ConfigT] = RuntimeConfig, source: str = "<text>") -> ConfigT:  # type: ignore[assignment]
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or "not valid YAML"
        raise ConfigError(f"{source}: unreadable YAML{where}: {problem}") from error
    if document is None:
        document = {}
    if not isinstance(document, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections, "
                          f"got {type(document).__name__}")
    try:
        return build_config(root, document, "")
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def build_config(cls: type[ConfigT], values: Mapping[str, Any], prefix: str) -> ConfigT:
    """Build ``cls`` from a mapping, validating every key against the field metadata."""
    fields = {item.name: item for item in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    unknown = [key for key in values if key not in fields]
    if unknown:
        key = unknown[0]
        allowed = ", ".join(fields)
        raise ConfigError(f"{_join(prefix, str(key))}: unknown key (allowed here: {allowed})")
    arguments: dict[str, Any] = {}
    for name, value in values.items():
        path = _join(prefix, name)
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            if value is None:  # a section whose keys are all commented out
                value = {}
            if not isinstance(value, dict):
                raise ConfigError(f"{path}: expected a mapping (section), got {_show(value)}")
            arguments[name] = build_config(hint, value, path)  # type: ignore[arg-type]
        else:
            arguments[name] = _check_value(path, value, hint, fields[name].metadata)
    instance = cls(**arguments)
    check = getattr(instance, "validate", None)
    if check is not None:
        check(prefix)
    return instance


def _check_value(path: str, value: Any, hint: Any, metadata: Mapping[str, Any]) -> Any:
    value = _check_type(path, value, hint)
    low, high, choices = metadata.get("low"), metadata.get("high"), metadata.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{path}: {_show(value)} is not allowed (one of: {', '.join(choices)})")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{path}: {_show(value)} is not a finite number")
        if (low is not None and value < low) or (high is not None and value > high):
            raise ConfigError(f"{path}: {_show(value)} is out of range (allowed {low} .. {high})")
    return value


def _check_type(path: str, value: Any, hint: Any) -> Any:
    origin = typing.get_origin(hint)
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {_show(value)}")
        (item_hint,) = typing.get_args(hint)
        return [_check_type(f"{path}[{index}]", item, item_hint) for index, item in enumerate(value)]
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {_show(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {_show(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {_show(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {_show(value)}")
        return value
    raise TypeError(f"unsupported configuration type {hint!r} at {path}")  # a schema bug


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _show(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (dict, list)):
        return f"{type(value).__name__} {json.dumps(value, default=str)[:60]}"
    return f"{value!r} ({type(value).__name__})"


def config_to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)


def config_hash(config: Any) -> str:
    """A short stable hash of the effective configuration (logged at start-up)."""
    canonical = json.dumps(config_to_dict(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:12]


def render_defaults(root: type = RuntimeConfig, section_docs: Mapping[str, str] = SECTION_DOCS) -> str:
    """The whole default file as YAML, with a comment per key."""
    lines = ["# rowpilot configuration: every key with its default value.",
             "# SI units everywhere (m, s, rad, m/s)."]
    instance = root()
    for section in dataclasses.fields(root):
        value = getattr(instance, section.name)
        lines.append("")
        lines.append(f"# {section_docs.get(section.name, section.name)}")
        lines.append(f"{section.name}:")
        for item in dataclasses.fields(value):
            meta = item.metadata
            allowed = ""
            if meta.get("choices"):
                allowed = f" [{' | '.join(meta['choices'])}]"
            elif meta.get("low") is not None:
                allowed = f" [{meta['low']} .. {meta['high']}]"
            lines.append(f"  # {meta.get('doc', '')}{allowed}")
            # JSON is valid YAML flow syntax and keeps nested rule tables on one line.
            lines.append(f"  {item.name}: {json.dumps(getattr(value, item.name))}")
    return "\n".join(lines) + "\n"
