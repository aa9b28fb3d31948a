"""The operator emulator: START after a delay (with RowCount), then keep-alives if set."""

from __future__ import annotations

import can
from cantools.database import Database

from drivers.peer_encoders import OperatorPeer
from firmware.supervisor import OperatorCommand
from tools.bench.scenario_schema import OperatorConfig


class OperatorEmulator:
    def __init__(self, database: Database, config: OperatorConfig, row_count: int) -> None:
        self.config = config
        self.row_count = row_count
        self.encoder = OperatorPeer(database)
        self.started = False

    def message(self, now: float) -> can.Message | None:
        """The operator's frame due at ``now``, if any (START once, then keep-alives)."""
        if not self.started:
            if now + 1e-9 < self.config.start_delay_s:
                return None
            self.started = True
            return self.encoder.message(OperatorCommand.START, self.row_count, now)
        if self.config.keepalive_hz > 0.0:
            return self.encoder.message(OperatorCommand.NONE, 0, now)
        return None

    def send(self, command: OperatorCommand, now: float) -> can.Message:
        """A command at ``now`` (tests and scripted scenarios: PAUSE, ESTOP, ...)."""
        return self.encoder.message(command, self.row_count, now)
