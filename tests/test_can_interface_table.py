"""docs/CAN_INTERFACE.md is the table generated from the DBC (regenerate on change)."""

from __future__ import annotations

from pathlib import Path

from drivers.can_database import load_database
from tools.can_interface_table import interface_table, update_readme

DOCUMENT = Path(__file__).resolve().parent.parent / "docs" / "CAN_INTERFACE.md"
README = Path(__file__).resolve().parent.parent / "README.md"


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


def test_readme_documents_the_interface_from_the_dbc() -> None:
    text = README.read_text(encoding="utf-8")
    assert update_readme(text, load_database()) == text, (
        "the README's CAN tables are stale: run python -m tools.can_interface_table "
        "--readme README.md")
    assert "| 0x101 | PERCEPTION_LEFT_LINE |" in text
