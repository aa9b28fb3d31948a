"""The exception hierarchy of rowpilot: callers catch ``RowpilotError`` or one branch."""

from __future__ import annotations


class RowpilotError(Exception):
    """Base of every error rowpilot raises on purpose."""


class ConfigError(RowpilotError):
    """A configuration file or value was refused; the message names the key path."""


class DatabaseError(RowpilotError):
    """The DBC files are missing or do not match the CAN contract."""


class BusError(RowpilotError):
    """A CAN bus could not be opened or used."""


class LogFormatError(RowpilotError):
    """A CAN log could not be read (empty, truncated, unknown format)."""
