"""docs/CAN_INTERFACE.md is the table generated from the DBC (regenerate on change)."""

from __future__ import annotations

from pathlib import Path

from drivers.can_database import load_database
from tools.can_interface_table import interface_table

DOCUMENT = Path(__file__).resolve().parent.parent / "docs" / "CAN_INTERFACE.md"


def test_document_matches_the_dbc() -> None:
    expected = interface_table(load_database())
    assert DOCUMENT.read_text(encoding="utf-8") == expected, (
        "docs/CAN_INTERFACE.md is stale: run python -m tools.can_interface_table "
        "> docs/CAN_INTERFACE.md")


def test_table_lists_every_message_and_signal() -> None:
    text = interface_table(load_database())
    for message in load_database().messages:
        assert f"| 0x{message.frame_id:03X} | {message.name} |" in text
        for signal in message.signals:
            assert f"| {message.name} | {signal.name} |" in text
