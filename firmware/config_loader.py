"""Load, validate and print configuration records (any tree of config dataclasses).

A file is refused as a whole before anything is opened: unknown keys, wrong types,
out-of-range values and unreadable YAML raise ``ConfigError`` with one message naming the
key path, the value and what is allowed. Before the keys are checked, the YAML node tree is
inspected: duplicate keys (YAML would keep the last one silently), values the YAML
constructors cannot build (an impossible date, an integer of thousands of digits) and
documents that aliases expand beyond ``MAXIMUM_VALUES`` are refused with their key path too.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import reprlib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from firmware.config_schema import SECTION_DOCS, RuntimeConfig
from firmware.errors import ConfigError

ConfigT = TypeVar("ConfigT")

# Values (mapping entries, list items, scalars) a document may expand to, aliases counted
# at every use: the default file has a few hundred; an alias bomb has billions.
MAXIMUM_VALUES = 100_000
_MERGE_TAG = "tag:yaml.org,2002:merge"

_PREVIEW = reprlib.Repr()
_PREVIEW.maxstring = 60
_PREVIEW.maxother = 60
_PREVIEW.maxlong = 40


def load_config(path: str | Path, root: type[ConfigT] = RuntimeConfig) -> ConfigT:  # type: ignore[assignment]
    """Read a YAML file into ``root``; keys it does not set keep their defaults."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the configuration file: {error.strerror}") from error
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a text file (not UTF-8 at byte {error.start})") from error
    return parse_config(text, root, source=str(path))


def parse_config(text: str, root: type[ConfigT] = RuntimeConfig, source: str = "<text>") -> ConfigT:  # type: ignore[assignment]
    try:
        document = _read_yaml(text)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = (getattr(error, "problem", None) or getattr(error, "reason", None)
                   or "not valid YAML")
        raise ConfigError(f"{source}: unreadable YAML{where}: {problem}") from error
    except RecursionError as error:
        raise ConfigError(f"{source}: unreadable YAML: nested too deeply") from error
    if document is None:
        document = {}
    if not isinstance(document, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections, "
                          f"got {type(document).__name__}")
    try:
        return build_config(root, document, "")
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def _read_yaml(text: str) -> Any:
    """``yaml.safe_load`` with the node tree inspected before the document is built."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _inspect_node(loader, node, "", [MAXIMUM_VALUES])
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _inspect_node(loader: yaml.SafeLoader, node: yaml.Node, path: str, budget: list[int]) -> None:
    """Refuse duplicate keys, unbuildable scalars and alias bombs, naming the key path."""
    budget[0] -= 1
    if budget[0] < 0:
        raise ConfigError(f"{path or 'the document'}: the document expands to more than "
                          f"{MAXIMUM_VALUES} values (aliases?)")
    if isinstance(node, yaml.MappingNode):
        lines: dict[tuple[str, str], int] = {}
        for key_node, value_node in node.value:
            name = "?"
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE_TAG:
                _build_scalar(loader, key_node, path)
                name = key_node.value
                line = key_node.start_mark.line + 1
                if (key_node.tag, name) in lines:
                    raise ConfigError(f"{_join(path, name)}: duplicate key (lines "
                                      f"{lines[key_node.tag, name]} and {line})")
                lines[key_node.tag, name] = line
            _inspect_node(loader, value_node, _join(path, name), budget)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _inspect_node(loader, item, f"{path}[{index}]", budget)
    elif isinstance(node, yaml.ScalarNode):
        _build_scalar(loader, node, path)


def _build_scalar(loader: yaml.SafeLoader, node: yaml.ScalarNode, path: str) -> None:
    """Build one scalar now (the loader keeps it for the document) to name its key on failure."""
    try:
        loader.construct_object(node)
    except (ValueError, TypeError, OverflowError) as error:  # e.g. 2026-13-45, 5000 digits
        raise ConfigError(f"{path or 'the document'}: unreadable value "
                          f"{_PREVIEW.repr(node.value)} at line {node.start_mark.line + 1}: "
                          f"{error}") from None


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
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if number and ((low is not None and value < low) or (high is not None and value > high)):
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
        try:
            number = float(value)
        except OverflowError:  # an integer of hundreds of digits
            raise ConfigError(f"{path}: {_show(value)} is out of range (too large for a "
                              f"number)") from None
        # here, not in _check_value, so that list items (fuzzy peaks) are checked too
        if not math.isfinite(number):
            raise ConfigError(f"{path}: {_show(value)} is not a finite number")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {_show(value)}")
        return value
    raise TypeError(f"unsupported configuration type {hint!r} at {path}")  # a schema bug


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _show(value: Any) -> str:
    """A short preview: bounded for any value (huge integers, alias-shared lists, odd keys)."""
    if isinstance(value, str):
        return _PREVIEW.repr(value)
    if isinstance(value, (dict, list)):
        return f"{type(value).__name__} {_PREVIEW.repr(value)}"
    return f"{_PREVIEW.repr(value)} ({type(value).__name__})"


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
