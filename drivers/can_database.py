"""Loads the bus DBC shipped as package data in ``dbc/`` (one DBC for the whole bus)."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import cantools
from cantools.database import Database
from cantools.database.can.message import Message

from firmware.errors import DatabaseError

DBC_PACKAGE = "dbc"
DBC_FILE = "rowpilot.dbc"
DATA_ID_ATTRIBUTE = "DataId"


@lru_cache(maxsize=1)
def load_database() -> Database:
    """The bus database, parsed once (strict: overlapping or out-of-frame signals fail)."""
    try:
        text = resources.files(DBC_PACKAGE).joinpath(DBC_FILE).read_text(encoding="utf-8")
        database = cantools.database.load_string(text, database_format="dbc", strict=True)
    except (OSError, ValueError, cantools.database.UnsupportedDatabaseFormatError) as error:
        raise DatabaseError(f"cannot load {DBC_PACKAGE}/{DBC_FILE}: {error}") from error
    if not isinstance(database, Database):
        raise DatabaseError(f"{DBC_PACKAGE}/{DBC_FILE} is not a CAN database")
    return database


def data_id_of(message: Message) -> int:
    """The E2E data ID of a message (DBC attribute ``DataId``)."""
    try:
        return int(message.dbc.attributes[DATA_ID_ATTRIBUTE].value)  # type: ignore[union-attr]
    except (AttributeError, KeyError) as error:
        raise DatabaseError(f"message {message.name} has no {DATA_ID_ATTRIBUTE} attribute") from error
