"""The surface plot writes a PNG."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from fuzzy_test_support import SMALL

from firmware.fuzzy_surface import plot_fuzzy_surface


def test_png_is_written(tmp_path: Path) -> None:
    config = dataclasses.replace(SMALL, cache_dir=str(tmp_path / "cache"))
    written = plot_fuzzy_surface(config, tmp_path / "plots" / "surface.png")
    data = written.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    assert len(data) > 10_000
