"""Markdown tables of the CAN messages and signals, generated from the shipped DBC.

    python -m tools.can_interface_table > docs/CAN_INTERFACE.md

``tests/test_can_interface_table.py`` checks that the committed document is up to date.
"""

from __future__ import annotations

import sys

from cantools.database import Database
from cantools.database.can.signal import Signal

from drivers.can_database import data_id_of, load_database

HEADER = """# CAN interface

Generated from `dbc/rowpilot.dbc` by `python -m tools.can_interface_table`; do not edit.
Classic CAN 2.0A, 11-bit IDs, DLC 8, Intel byte order. Every frame carries `Crc` 0|8
(CRC-8/AUTOSAR, E2E profile 2, over bytes 1..7 and the data ID) and `Counter` 8|4
(+1 per transmission; the three perception frames of one cycle share it).
"""


def _number(value: float | None) -> str:
    if value is None:
        return ""
    return f"{value:g}"


def _choices(signal: Signal) -> str:
    if not signal.choices:
        return ""
    return ", ".join(f"{int(value)} {name}" for value, name in sorted(signal.choices.items()))


def _cycle_time(message: object) -> str:
    try:
        value = message.dbc.attributes["GenMsgCycleTime"].value  # type: ignore[attr-defined]
    except (AttributeError, KeyError):
        return ""
    return f"{value} ms" if value else ""


def interface_table(database: Database) -> str:
    lines = [HEADER, "## Messages", "",
             "| ID | name | sender | receivers | data ID | cycle | description |",
             "|---|---|---|---|---|---|---|"]
    messages = sorted(database.messages, key=lambda message: message.frame_id)
    for message in messages:
        lines.append(
            f"| 0x{message.frame_id:03X} | {message.name} | {', '.join(message.senders)} | "
            f"{', '.join(sorted(message.receivers))} | 0x{data_id_of(message):02X} | "
            f"{_cycle_time(message)} | {message.comment or ''} |")
    lines += ["", "## Signals", "",
              "| message | signal | start\\|length | signed | scale | offset | min | max "
              "| unit | values |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for message in messages:
        for signal in message.signals:
            lines.append(
                f"| {message.name} | {signal.name} | {signal.start}\\|{signal.length} | "
                f"{'yes' if signal.is_signed else 'no'} | {_number(signal.scale)} | "
                f"{_number(signal.offset)} | {_number(signal.minimum)} | "
                f"{_number(signal.maximum)} | {signal.unit or ''} | {_choices(signal)} |")
    return "\n".join(lines) + "\n"


README_BEGIN = "<!-- can-interface:begin -->"
README_END = "<!-- can-interface:end -->"


def readme_section(database: Database) -> str:
    """The message and signal tables as a README subsection (headings one level down)."""
    table = interface_table(database)
    body = table[table.index("## Messages"):]
    return body.replace("## Messages", "### Messages").replace("## Signals", "### Signals")


def update_readme(text: str, database: Database) -> str:
    """``text`` with the part between the README markers replaced by the generated tables."""
    start = text.index(README_BEGIN) + len(README_BEGIN)
    end = text.index(README_END)
    return f"{text[:start]}\n{readme_section(database)}{text[end:]}"


def main() -> int:
    """Print docs/CAN_INTERFACE.md; with --readme FILE, update that README in place."""
    arguments = sys.argv[1:]
    database = load_database()
    if arguments[:1] == ["--readme"] and len(arguments) == 2:
        path = arguments[1]
        with open(path, encoding="utf-8") as readme:
            text = readme.read()
        with open(path, "w", encoding="utf-8") as readme:
            readme.write(update_readme(text, database))
        return 0
    sys.stdout.write(interface_table(database))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
