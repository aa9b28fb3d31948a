"""Seeded mutations of the default configuration file, each labelled with what must happen.

The base is the default file (``rowpilot config --defaults``: ``render_defaults``), and the
keys, types and allowed values come from the schema itself (``config_schema`` field
metadata low/high/choices), so a new key is fuzzed without touching this file. A mutation
breaks exactly one thing, so the loader's first error is the one it is labelled with: its
``kind`` and the ``key`` path the refusal must name (``None`` where no key can be named:
not YAML, not text, a top level that is not a mapping). ``expected_accepted`` mutations stay
valid by the loader's real rules:

* a missing key keeps its default, and a missing, empty (``loop:``) or ``{}`` section keeps
  all its defaults; so does an empty file: the loader allows them, so they are valid here;
* a misspelt key is *not* a missing key: it is an unknown key and refused (otherwise a
  typo would silently run the default);
* a duplicate key is refused (YAML alone would keep the last one silently).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import random
import string
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import yaml

from firmware.config_loader import MAXIMUM_VALUES, render_defaults
from firmware.config_schema import RuntimeConfig

# Valid in-range mutations leave these alone: a fuzzy design change means a table compile
# of seconds (``valid.fuzzy_design`` uses a small cheap one instead), and paths would write
# files outside the run's directory.
NOT_FUZZED_VALID = ("fuzzy.", "recorder.path")


@dataclass(slots=True, frozen=True)
class Setting:
    """One scalar or list key of the schema with its allowed values."""

    section: str
    name: str
    hint: Any
    default: Any
    low: float | None
    high: float | None
    choices: tuple[str, ...] | None

    @property
    def path(self) -> str:
        return f"{self.section}.{self.name}"


@dataclass(slots=True, frozen=True)
class Mutation:
    """One configuration file and the outcome it must have."""

    index: int
    kind: str
    key: str | None  # the key path the refusal must name at the head of the message
    expected_accepted: bool
    description: str
    content: bytes
    message: str = ""  # a fragment the refusal must also contain ("" = the key is enough)
    key_is_prefix: bool = False  # the message names a path below `key` (an alias bomb)


def schema_settings(root: type = RuntimeConfig) -> list[Setting]:
    settings = []
    defaults = root()
    for section in dataclasses.fields(root):
        hints = typing.get_type_hints(type(getattr(defaults, section.name)))
        for item in dataclasses.fields(getattr(defaults, section.name)):
            meta = item.metadata
            settings.append(Setting(section.name, item.name, hints[item.name],
                                    getattr(getattr(defaults, section.name), item.name),
                                    meta.get("low"), meta.get("high"), meta.get("choices")))
    return settings


def default_text() -> str:
    return render_defaults()


def default_document() -> dict[str, dict[str, Any]]:
    document: dict[str, dict[str, Any]] = yaml.safe_load(default_text())
    return document


def dump(document: Any) -> bytes:
    return yaml.safe_dump(document, sort_keys=False, default_flow_style=None,
                          width=10_000).encode()


class ConfigFuzzer:
    """``generate(count, valid)``: ``count`` refused and ``valid`` accepted mutations."""

    def __init__(self, seed: int, cache_dir: str = "") -> None:
        self.random = random.Random(seed)
        self.settings = schema_settings()
        self.base = default_document()
        self.text = default_text()
        self.cache_dir = cache_dir  # for valid.fuzzy_design (compiled tables go there)
        self._index = 0
        self.refusing: list[Callable[[], Mutation]] = [
            self.string_for_number, self.bool_for_number, self.number_for_string,
            self.number_for_bool, self.string_for_bool, self.float_for_integer,
            self.null_value, self.list_for_scalar, self.mapping_for_scalar,
            self.scalar_for_list, self.list_item_type, self.date_for_number,
            self.below_range, self.above_range, self.not_finite, self.huge_number,
            self.bad_choice, self.bad_channel, self.misspelt_key, self.extra_key, self.unknown_section,
            self.duplicate_key, self.duplicate_section, self.section_wrong_type,
            self.top_level_wrong_type, self.not_yaml, self.not_text, self.cross_field,
            self.unbuildable_value, self.deep_nesting, self.alias_bomb,
        ]
        self.accepting: list[Callable[[], Mutation]] = [
            self.valid_in_range, self.valid_boundary, self.valid_int_for_float,
            self.valid_missing_key, self.valid_missing_section, self.valid_empty_section,
            self.valid_empty_file, self.valid_reordered, self.valid_fuzzy_design,
        ]

    def generate(self, count: int, valid: int = 0) -> list[Mutation]:
        """Every kind in turn (so a small count still covers them all), targets seeded."""
        mutations = [self.refusing[index % len(self.refusing)]() for index in range(count)]
        mutations += [self.accepting[index % len(self.accepting)]() for index in range(valid)]
        return mutations

    # -- helpers ----------------------------------------------------------------------
    def _pick(self, predicate: Callable[[Setting], bool]) -> Setting:
        return self.random.choice([item for item in self.settings if predicate(item)])

    def _with(self, setting: Setting, value: Any) -> dict[str, Any]:
        document = copy.deepcopy(self.base)
        document[setting.section][setting.name] = value
        return document

    def _make(self, kind: str, key: str | None, description: str, content: bytes | dict[str, Any],
              message: str = "", accepted: bool = False, key_is_prefix: bool = False
              ) -> Mutation:
        if isinstance(content, dict):
            content = dump(content)
        self._index += 1
        return Mutation(self._index, kind, key, accepted, description, content, message,
                        key_is_prefix)

    def _set(self, kind: str, setting: Setting, value: Any, message: str = "") -> Mutation:
        return self._make(kind, setting.path, f"{setting.path} = {value!r}"[:120],
                          self._with(setting, value), message)

    def _replace_line(self, setting: Setting, raw: str) -> bytes:
        """The default text with one key's value written verbatim (YAML the dumper avoids)."""
        lines = self.text.splitlines()
        section = lines.index(f"{setting.section}:")
        prefix = f"  {setting.name}: "
        line = next(index for index in range(section, len(lines))
                    if lines[index].startswith(prefix))
        lines[line] = prefix + raw
        return ("\n".join(lines) + "\n").encode()

    @staticmethod
    def _is_number(setting: Setting) -> bool:
        return setting.hint in (int, float)

    # -- wrong types ------------------------------------------------------------------
    def string_for_number(self) -> Mutation:
        setting = self._pick(self._is_number)
        value = self.random.choice([str(setting.default), f"{setting.default} Hz", "fast",
                                    "", " ", "1,5", "0x10"])
        return self._set("string_for_number", setting, value, "expected a")

    def bool_for_number(self) -> Mutation:
        setting = self._pick(self._is_number)
        return self._set("bool_for_number", setting, self.random.choice([True, False]),
                         "expected a")

    def number_for_string(self) -> Mutation:
        setting = self._pick(lambda item: item.hint is str)
        value = self.random.choice([0, 1, 7, -3, 2.5, 1e9])
        return self._set("number_for_string", setting, value, "expected a string")

    def number_for_bool(self) -> Mutation:
        setting = self._pick(lambda item: item.hint is bool)
        return self._set("number_for_bool", setting, self.random.choice([0, 1, 2, 0.5, -1]),
                         "expected true or false")

    def string_for_bool(self) -> Mutation:
        setting = self._pick(lambda item: item.hint is bool)
        value = self.random.choice(["true", "false", "yes", "no", "on", "off", "1", ""])
        return self._set("string_for_bool", setting, value, "expected true or false")

    def float_for_integer(self) -> Mutation:
        setting = self._pick(lambda item: item.hint is int)
        value = self.random.choice([float(setting.default), setting.default + 0.5, 1e3, 2.5])
        return self._set("float_for_integer", setting, value, "expected an integer")

    def null_value(self) -> Mutation:
        setting = self._pick(lambda item: True)
        return self._set("null_value", setting, None, "got None")

    def list_for_scalar(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is not list)
        return self._set("list_for_scalar", setting, [setting.default], "got list")

    def mapping_for_scalar(self) -> Mutation:
        setting = self._pick(lambda item: True)
        return self._set("mapping_for_scalar", setting, {"value": setting.default}, "got dict")

    def scalar_for_list(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is list)
        value = self.random.choice(["center", 0.5, 3, True])
        return self._set("scalar_for_list", setting, value, "expected a list")

    def list_item_type(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is list)
        value = copy.deepcopy(setting.default)
        path = [self.random.randrange(len(value))]
        container = value
        while isinstance(container[path[-1]], list):  # down to a leaf of the rule table
            container = container[path[-1]]
            path.append(self.random.randrange(len(container)))
        leaf = container[path[-1]]
        container[path[-1]] = self.random.choice(
            ["x", True, None, {"a": 1}] if isinstance(leaf, float) else [1, 0.5, True, None])
        key = setting.path + "".join(f"[{index}]" for index in path)
        return self._make("list_item_type", key, f"{key} = {container[path[-1]]!r}",
                          self._with(setting, value), "expected a")

    def date_for_number(self) -> Mutation:
        setting = self._pick(self._is_number)
        return self._make("date_for_number", setting.path, f"{setting.path} = 2026-01-01",
                          self._replace_line(setting, "2026-01-01"), "date")

    # -- out of range ----------------------------------------------------------------
    def _outside(self, setting: Setting, below: bool) -> Any:
        bound = setting.low if below else setting.high
        assert bound is not None
        step = -1 if below else 1
        if setting.hint is int:
            return int(bound) + step * self.random.choice([1, 2, 10, 10 ** 6])
        span = (setting.high or 1.0) - (setting.low or 0.0)
        return self.random.choice([
            math.nextafter(bound, step * math.inf),  # the smallest step past the bound
            bound + step * span * self.random.uniform(0.001, 1.0),
            bound + step * 1e6,
        ])

    def below_range(self) -> Mutation:
        setting = self._pick(lambda item: item.low is not None and self._is_number(item))
        return self._set("below_range", setting, self._outside(setting, True), "out of range")

    def above_range(self) -> Mutation:
        setting = self._pick(lambda item: item.high is not None and self._is_number(item))
        return self._set("above_range", setting, self._outside(setting, False), "out of range")

    def not_finite(self) -> Mutation:
        value = self.random.choice([math.nan, math.inf, -math.inf])
        if self.random.random() < 0.3:  # a list item (fuzzy term peaks)
            setting = self._pick(lambda item: typing.get_origin(item.hint) is list
                                 and typing.get_args(item.hint) == (float,))
            peaks = list(setting.default)
            index = self.random.randrange(len(peaks))
            peaks[index] = value
            return self._make("not_finite", f"{setting.path}[{index}]",
                              f"{setting.path}[{index}] = {value}", self._with(setting, peaks),
                              "not a finite number")
        setting = self._pick(lambda item: item.hint is float)
        return self._set("not_finite", setting, value, "not a finite number")

    def huge_number(self) -> Mutation:
        setting = self._pick(self._is_number)
        digits = self.random.choice([20, 400, 5000])
        raw = self.random.choice(["9" * digits, "-" + "9" * digits, "1.0e+400", "-1.0e+400"])
        if setting.hint is int and raw.endswith("e+400"):
            message = "expected an integer"
        elif digits == 5000 and not raw.endswith("e+400"):
            message = "unreadable value"
        elif raw.endswith("e+400"):
            message = "not a finite number"
        elif setting.hint is float and digits > 300:
            message = "too large for a number"
        else:
            message = "out of range"
        return self._make("huge_number", setting.path,
                          f"{setting.path} = {raw[:12]}... ({len(raw)} characters)",
                          self._replace_line(setting, raw), message)

    def bad_choice(self) -> Mutation:
        setting = self._pick(lambda item: item.choices is not None)
        assert setting.choices is not None
        choice = self.random.choice(setting.choices)
        others = [other for item in self.settings if item.choices and item is not setting
                  for other in item.choices if other not in setting.choices]
        value = self.random.choice([choice.upper(), choice.capitalize(), f" {choice} ",
                                    choice[:-1], choice + "s", "", self.random.choice(others)])
        if value in setting.choices:
            value = choice + "_"
        return self._set("bad_choice", setting, value, "is not allowed")

    def bad_channel(self) -> Mutation:
        setting = next(item for item in self.settings if item.path == "bus.channel")
        raw = self.random.choice(['""', '"can 0"', '"can0\\n"', '"c\u00e4n"', '"\\ud800"',
                                  '"' + "c" * 256 + '"'])
        return self._make("bad_channel", setting.path, f"bus.channel = {raw[:20]}",
                          self._replace_line(setting, raw), "not a channel name")

    # -- keys and sections ------------------------------------------------------------
    def _misspell(self, name: str, taken: set[str]) -> str:
        for _ in range(100):
            position = self.random.randrange(len(name))
            operation = self.random.randrange(6)
            if operation == 0:
                spelt = name[:position] + name[position + 1:]
            elif operation == 1 and position + 1 < len(name):
                spelt = (name[:position] + name[position + 1] + name[position]
                         + name[position + 2:])
            elif operation == 2:
                spelt = name[:position] + name[position] + name[position:]
            elif operation == 3:
                spelt = name[:position] + self.random.choice(string.ascii_lowercase) \
                    + name[position + 1:]
            elif operation == 4:
                spelt = name.replace("_", "-") if "_" in name else name.capitalize()
            else:
                spelt = name.upper() if self.random.random() < 0.5 else name + "s"
            if spelt and spelt not in taken:
                return spelt
        return name + "_typo"

    def misspelt_key(self) -> Mutation:
        setting = self._pick(lambda item: True)
        section = self.base[setting.section]
        spelt = self._misspell(setting.name, set(section))
        document = copy.deepcopy(self.base)
        document[setting.section] = {spelt if key == setting.name else key: value
                                     for key, value in section.items()}
        return self._make("misspelt_key", f"{setting.section}.{spelt}",
                          f"{setting.path} spelt {spelt!r}", document, "unknown key")

    def extra_key(self) -> Mutation:
        setting = self._pick(lambda item: True)
        names = set(self.base[setting.section])
        foreign = [item.name for item in self.settings if item.name not in names]
        name = self.random.choice([*foreign, "enabled", "comment", "version", "x"])
        document = copy.deepcopy(self.base)
        document[setting.section][name] = setting.default
        return self._make("extra_key", f"{setting.section}.{name}",
                          f"{setting.section} with an extra key {name!r}", document,
                          "unknown key")

    def unknown_section(self) -> Mutation:
        section = self.random.choice(list(self.base))
        name = self.random.choice([self._misspell(section, set(self.base)), "wheels",
                                   "motors", "lidar"])
        document = copy.deepcopy(self.base)
        if self.random.random() < 0.5:  # misspelt: the section's keys under the wrong name
            document = {name if key == section else key: value for key, value in document.items()}
        else:
            document[name] = {"enabled": True}
        return self._make("unknown_section", name, f"section {name!r}", document, "unknown key")

    def duplicate_key(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is not list)
        lines = self.text.splitlines()
        section = lines.index(f"{setting.section}:")
        prefix = f"  {setting.name}: "
        line = next(index for index in range(section, len(lines))
                    if lines[index].startswith(prefix))
        lines.insert(line + 1, lines[line])  # same value twice: still ambiguous intent
        return self._make("duplicate_key", setting.path, f"{setting.path} twice",
                          ("\n".join(lines) + "\n").encode(), "duplicate key")

    def duplicate_section(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is not list)
        text = self.text + f"{setting.section}:\n  {setting.name}: {json.dumps(setting.default)}\n"
        return self._make("duplicate_section", setting.section,
                          f"section {setting.section} twice", text.encode(), "duplicate key")

    def section_wrong_type(self) -> Mutation:
        section = self.random.choice(list(self.base))
        value: Any = self.random.choice([list(self.base[section].values())[:2], 5, "on", True,
                                         [self.base[section]]])
        document: dict[str, Any] = copy.deepcopy(self.base)
        document[section] = value
        return self._make("section_wrong_type", section, f"section {section} = {value!r}"[:120],
                          document, "expected a mapping (section)")

    def top_level_wrong_type(self) -> Mutation:
        value = self.random.choice([list(self.base.items())[:2], list(self.base), 42, 1.5,
                                    "rowpilot", True, [self.base]])
        return self._make("top_level_wrong_type", None, f"top level = {type(value).__name__}",
                          dump(value), "the top level must be a mapping")

    # -- not YAML, not text -----------------------------------------------------------
    def not_yaml(self) -> Mutation:
        lines = self.text.splitlines()
        rules = next(index for index, line in enumerate(lines) if line.startswith("  rules: "))
        variants = {
            "truncated inside the rule table": "\n".join(
                [*lines[:rules], lines[rules][:self.random.randrange(12, len(lines[rules]) - 2)]]),
            "unclosed quote": self.text.replace('channel: "can0"', 'channel: "can0'),
            "tab indentation": self.text.replace("\n  rate_hz:", "\n\trate_hz:"),
            "key indented deeper": self.text.replace("\n  max_frames_per_cycle:",
                                                     "\n      max_frames_per_cycle:"),
            "two values on a line": self.text.replace("rate_hz: 100.0", "rate_hz: 100.0: 50"),
            "invalid escape": self.text.replace('channel: "can0"', 'channel: "can\\q0"'),
            "INI file": "[loop]\nrate_hz = 100\n[bus]\nchannel = can0\n",
            "unbalanced brackets": "loop: {rate_hz: [100}\n",
            "NUL character": self.text.replace("rate_hz: 100.0", "rate_hz: 100.0\x00"),
            "undefined alias": self.text.replace("rate_hz: 100.0", "rate_hz: *rate"),
            "two documents": self.text + "---\nloop: {}\n",
        }
        name = self.random.choice(sorted(variants))
        return self._make("not_yaml", None, name, variants[name].encode(), "unreadable YAML")

    def not_text(self) -> Mutation:
        variants = {
            "random bytes": bytes(self.random.randrange(128, 256) for _ in range(200)),
            "PNG header": b"\x89PNG\r\n\x1a\n" + bytes(self.random.randrange(256) for _ in range(64)),
            "Latin-1 text": "bus:\n  channel: \"caf\xe9\"\n".encode("latin-1"),
            "UTF-16 with BOM": self.text.encode("utf-16"),
            "gzip": b"\x1f\x8b\x08\x00" + bytes(self.random.randrange(256) for _ in range(64)),
        }
        name = self.random.choice(sorted(variants))
        data = variants[name]
        # a chance of valid UTF-8 in random bytes is zero for these (0x80..0xff only)
        return self._make("not_text", None, name, data, "not a text file")

    # -- cross-field checks (FuzzyConfig.validate) ------------------------------------
    def cross_field(self) -> Mutation:
        fuzzy = copy.deepcopy(self.base["fuzzy"])
        name = self.random.choice(["position", "orientation", "output"])
        terms, peaks = fuzzy[f"{name}_terms"], fuzzy[f"{name}_peaks"]
        variant = self.random.randrange(9)
        if variant == 0:
            peaks.pop(self.random.randrange(len(peaks)))
            key, what = f"fuzzy.{name}_peaks", "one peak fewer than terms"
        elif variant == 1:
            index = self.random.randrange(1, len(peaks))
            peaks[index] = peaks[index - 1]
            key, what = f"fuzzy.{name}_peaks[{index}]", "two equal peaks"
        elif variant == 2:
            index = self.random.randrange(1, len(peaks))
            peaks[index - 1], peaks[index] = peaks[index], peaks[index - 1]
            key, what = f"fuzzy.{name}_peaks[{index}]", "peaks out of order"
        elif variant == 3:
            index = self.random.randrange(1, len(terms))
            terms[index] = terms[index - 1]
            key, what = f"fuzzy.{name}_terms", "a term name twice"
        elif variant == 4:
            fuzzy[f"{name}_terms"], fuzzy[f"{name}_peaks"] = terms[:1], peaks[:1]
            key, what = f"fuzzy.{name}_terms", "one term only"
        elif variant == 5:
            fuzzy["output_peaks"][-1] = 1.5
            key, what = "fuzzy.output_peaks", "an output peak above 1"
        elif variant == 6:
            fuzzy["rules"].pop(self.random.randrange(len(fuzzy["rules"])))
            key, what = "fuzzy.rules", "a rule row missing"
        elif variant == 7:
            row = self.random.randrange(len(fuzzy["rules"]))
            fuzzy["rules"][row].append(["nf", "nf"])
            key, what = f"fuzzy.rules[{row}]", "a rule row one entry too long"
        else:
            row, column = (self.random.randrange(len(fuzzy["rules"])),
                           self.random.randrange(len(fuzzy["rules"][0])))
            fuzzy["rules"][row][column] = self.random.choice(
                [["mf"], ["mf", "mf", "mf"], ["mf", "fast"], ["zz", "mf"]])
            key, what = f"fuzzy.rules[{row}][{column}]", "a bad rule entry"
        document = copy.deepcopy(self.base)
        document["fuzzy"] = fuzzy
        return self._make("cross_field", key, what, document)

    # -- values YAML cannot build, and documents too large to build -------------------
    def unbuildable_value(self) -> Mutation:
        setting = self._pick(lambda item: typing.get_origin(item.hint) is not list)
        raw = self.random.choice(["2026-13-45", "2026-02-30", "!!int twelve", "!!float x",
                                  "!!binary '%%'"])
        # '%%' is base64 of nothing: bytes b'', which no key accepts
        message = "(bytes)" if raw.startswith("!!binary") else "unreadable value"
        return self._make("unbuildable_value", setting.path, f"{setting.path} = {raw}",
                          self._replace_line(setting, raw), message)

    def deep_nesting(self) -> Mutation:
        # the YAML composer gives up near 500 levels; deeper only costs parse time
        depth = self.random.choice([600, 700])
        setting = self._pick(lambda item: True)
        opening, closing = self.random.choice([("[", "]"), ("{a: ", "}")])
        raw = opening * depth + closing * depth
        return self._make("deep_nesting", None, f"{setting.path} nested {depth} deep",
                          self._replace_line(setting, raw), "nested too deeply")

    def alias_bomb(self) -> Mutation:
        section = self.random.choice(list(self.base))
        width = self.random.choice([10, 20])
        levels = math.ceil(math.log(MAXIMUM_VALUES * 10, width))
        body = "".join(f"  - &a{level} [{', '.join([f'*a{level - 1}'] * width) if level else 'x'}]\n"
                       for level in range(levels))
        lines = self.text.splitlines(keepends=True)
        start = lines.index(f"{section}:\n") + 1
        end = start
        while end < len(lines) and lines[end].startswith("  "):
            end += 1
        text = "".join(lines[:start]) + body + "".join(lines[end:])
        return self._make("alias_bomb", section, f"{section}: {width}**{levels} values",
                          text.encode(), "values (aliases?)", key_is_prefix=True)

    # -- valid ------------------------------------------------------------------------
    def _valid_setting(self, predicate: Callable[[Setting], bool]) -> Setting:
        return self._pick(lambda item: not item.path.startswith(NOT_FUZZED_VALID)
                          and predicate(item))

    def _accept(self, kind: str, description: str, content: bytes | dict[str, Any]) -> Mutation:
        return self._make(kind, None, description, content, accepted=True)

    def valid_in_range(self) -> Mutation:
        setting = self._valid_setting(lambda item: item.low is not None or item.choices
                                      is not None or item.hint is bool)
        value: Any
        if setting.choices:
            value = self.random.choice(setting.choices)
        elif setting.hint is bool:
            value = not setting.default
        elif setting.hint is int:
            value = self.random.randint(int(setting.low or 0), int(setting.high or 0))
        else:
            value = self.random.uniform(setting.low or 0.0, setting.high or 0.0)
        return self._accept("valid.in_range", f"{setting.path} = {value!r}",
                            self._with(setting, value))

    def valid_boundary(self) -> Mutation:
        setting = self._valid_setting(lambda item: item.low is not None)
        value = self.random.choice([setting.low, setting.high])
        if setting.hint is int:
            value = int(value or 0)
        return self._accept("valid.boundary", f"{setting.path} = {value!r} (a bound)",
                            self._with(setting, value))

    def valid_int_for_float(self) -> Mutation:
        setting = self._valid_setting(lambda item: item.hint is float and item.low is not None
                                      and math.ceil(item.low or 0) <= (item.high or 0))
        value = self.random.randint(math.ceil(setting.low or 0), math.floor(setting.high or 0))
        return self._accept("valid.int_for_float", f"{setting.path} = {value} (an integer)",
                            self._with(setting, value))

    def valid_missing_key(self) -> Mutation:
        setting = self._pick(lambda item: True)
        document = copy.deepcopy(self.base)
        del document[setting.section][setting.name]
        return self._accept("valid.missing_key", f"{setting.path} left out (its default)",
                            document)

    def valid_missing_section(self) -> Mutation:
        document = copy.deepcopy(self.base)
        section = self.random.choice(list(document))
        del document[section]
        return self._accept("valid.missing_section", f"section {section} left out", document)

    def valid_empty_section(self) -> Mutation:
        document: dict[str, Any] = copy.deepcopy(self.base)
        section = self.random.choice(list(document))
        value: dict[str, Any] | None = self.random.choice([None, {}])
        document[section] = value
        return self._accept("valid.empty_section", f"section {section} = {value!r}", document)

    def valid_empty_file(self) -> Mutation:
        content = self.random.choice([b"", b"\n\n", b"# only a comment\n", b"---\n", b"~\n"])
        return self._accept("valid.empty_file", f"{content!r} (every default)", content)

    def valid_reordered(self) -> Mutation:
        items = list(self.base.items())
        self.random.shuffle(items)
        document: dict[str, Any] = {}
        for section, values in items:
            keys = list(values.items())
            self.random.shuffle(keys)
            document[section] = dict(keys)
        return self._accept("valid.reordered", "sections and keys shuffled", document)

    def valid_fuzzy_design(self) -> Mutation:
        """A small design (compiled in a fraction of a second, into ``cache_dir``)."""
        document = copy.deepcopy(self.base)
        implication = self.random.choice(["min", "product"])
        document["fuzzy"].update(grid_points=11, universe_points=51, implication=implication,
                                 cache_dir=self.cache_dir)
        return self._accept("valid.fuzzy_design", f"fuzzy 11 x 51 points, {implication}",
                            document)

