"""The shipped DBC matches the CAN contract of SPEC §2 exactly."""

from __future__ import annotations

import math
from importlib import resources

import cantools
import pytest

from drivers.can_contract import MESSAGES, NODES, MessageContract
from drivers.can_database import data_id_of, load_database


def test_dbc_loads_strict_from_file() -> None:
    path = resources.files("dbc").joinpath("rowpilot.dbc")
    with resources.as_file(path) as real_path:
        database = cantools.database.load_file(str(real_path), strict=True)
    assert len(database.messages) == len(MESSAGES)


def test_nodes() -> None:
    assert sorted(node.name for node in load_database().nodes) == sorted(NODES)


def test_no_extra_messages() -> None:
    database = load_database()
    assert sorted(m.frame_id for m in database.messages) == sorted(c.frame_id for c in MESSAGES)


@pytest.mark.parametrize("contract", MESSAGES, ids=lambda contract: contract.name)
def test_message_matches_contract(contract: MessageContract) -> None:
    message = load_database().get_message_by_frame_id(contract.frame_id)
    assert message.name == contract.name
    assert not message.is_extended_frame
    assert not message.is_fd
    assert message.length == 8
    assert message.senders == [contract.sender]
    assert sorted(message.receivers) == sorted(contract.receivers)
    assert data_id_of(message) == contract.data_id
    assert [s.name for s in message.signals] == [s.name for s in contract.signals]
    for expected in contract.signals:
        signal = message.get_signal_by_name(expected.name)
        where = f"{contract.name}.{expected.name}"
        assert signal.start == expected.start, where
        assert signal.length == expected.length, where
        assert signal.byte_order == "little_endian", where
        assert signal.is_signed == expected.signed, where
        assert math.isclose(signal.scale, expected.scale), where
        assert math.isclose(signal.offset, expected.offset), where
        assert signal.minimum is not None and math.isclose(signal.minimum, expected.minimum), where
        assert signal.maximum is not None and math.isclose(signal.maximum, expected.maximum), where
        assert (signal.unit or "") == expected.unit, where
        assert sorted(signal.receivers) == sorted(contract.receivers), where
        choices = {int(value): str(name) for value, name in (signal.choices or {}).items()}
        assert choices == expected.choices, where
        # the range is what the raw bits can carry, never wider
        raw_low = -(1 << (signal.length - 1)) if signal.is_signed else 0
        raw_high = (1 << (signal.length - 1)) - 1 if signal.is_signed else (1 << signal.length) - 1
        assert signal.minimum >= raw_low * signal.scale + signal.offset - 1e-9, where
        assert signal.maximum <= raw_high * signal.scale + signal.offset + 1e-9, where
