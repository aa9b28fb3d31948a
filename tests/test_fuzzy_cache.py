"""Design-keyed table cache: hit, miss, corrupt files, unwritable places, no skfuzzy import."""

from __future__ import annotations

import dataclasses
import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fuzzy_test_support import SMALL

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_cache import cache_directory, cache_path, design_key
from firmware.fuzzy_compiler import load_or_compile_table
from firmware.fuzzy_controller import load_fuzzy_controller

REPOSITORY = Path(__file__).resolve().parent.parent


def _config(directory: Path, **changes: Any) -> FuzzyConfig:
    return dataclasses.replace(SMALL, cache_dir=str(directory), **changes)


def test_design_key_follows_the_design_not_the_location(tmp_path: Path) -> None:
    base = design_key(_config(tmp_path))
    assert base == design_key(_config(tmp_path / "elsewhere"))
    assert base != design_key(_config(tmp_path, implication="product"))
    assert base != design_key(_config(tmp_path, grid_points=45))
    rules = [[list(pair) for pair in row] for row in SMALL.rules]
    rules[0][0] = ["nf", "nf"]
    assert base != design_key(_config(tmp_path, rules=rules))
    assert len(base) == 64


def test_cache_directory_precedence(tmp_path: Path) -> None:
    environ = {"CACHE_DIRECTORY": "/var/cache/rowpilot:/var/cache/other",
               "XDG_CACHE_HOME": "/xdg", "HOME": "/home/robot"}
    assert cache_directory(_config(tmp_path), environ) == tmp_path
    assert cache_directory(SMALL, environ) == Path("/var/cache/rowpilot")
    del environ["CACHE_DIRECTORY"]
    assert cache_directory(SMALL, environ) == Path("/xdg/rowpilot")
    del environ["XDG_CACHE_HOME"]
    assert cache_directory(SMALL, environ) == Path("/home/robot/.cache/rowpilot")


def test_miss_then_hit_then_miss_on_a_new_design(tmp_path: Path) -> None:
    config = _config(tmp_path)
    first, source = load_or_compile_table(config)
    assert source == "compiled"
    assert cache_path(config, first.design_key).is_file()
    second, source = load_or_compile_table(config)
    assert source == "cache"
    np.testing.assert_array_equal(first.left, second.left)
    np.testing.assert_array_equal(first.right, second.right)
    _, source = load_or_compile_table(_config(tmp_path, implication="product"))
    assert source == "compiled"
    assert len(list(tmp_path.glob("fuzzy-table-*.npz"))) == 2
    assert list(tmp_path.glob("*.tmp")) == []


@pytest.mark.parametrize("damage", ["garbage", "truncated", "wrong key", "empty"])
def test_damaged_cache_is_rebuilt(tmp_path: Path, damage: str,
                                  caplog: pytest.LogCaptureFixture) -> None:
    config = _config(tmp_path)
    table, _ = load_or_compile_table(config)
    path = cache_path(config, table.design_key)
    if damage == "garbage":
        path.write_bytes(b"not a zip file at all")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:300])
    elif damage == "empty":
        path.write_bytes(b"")
    else:
        np.savez(path.with_suffix(""), position_axis=table.position_axis,
                 orientation_axis=table.orientation_axis, left=table.left, right=table.right,
                 main_diagonal=table.main_diagonal, design_key=np.array("0" * 64))
    with caplog.at_level(logging.WARNING):
        rebuilt, source = load_or_compile_table(config)
    assert source == "compiled"
    assert "unusable" in caplog.text
    np.testing.assert_array_equal(rebuilt.left, table.left)
    assert load_or_compile_table(config)[1] == "cache"  # the rebuild was written back


def test_unwritable_cache_keeps_the_table_in_memory(tmp_path: Path,
                                                   caplog: pytest.LogCaptureFixture) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    config = _config(blocker / "cache")  # mkdir fails even for root
    with caplog.at_level(logging.WARNING):
        controller = load_fuzzy_controller(config)
    assert "keeping it in memory only" in caplog.text
    assert controller(0.0, 0.0) == pytest.approx((0.889, 0.889), abs=0.001)


def test_warm_start_does_not_import_scikit_fuzzy(tmp_path: Path) -> None:
    load_fuzzy_controller(_config(tmp_path))  # warm the cache in this process
    script = textwrap.dedent(f"""
        import sys
        from firmware.config_loader import parse_config
        from firmware.config_schema import FuzzyConfig
        from firmware.fuzzy_controller import load_fuzzy_controller
        config = parse_config('''
            grid_points: {SMALL.grid_points}
            universe_points: {SMALL.universe_points}
            cache_dir: {str(tmp_path)!r}
        ''', FuzzyConfig)
        left, right = load_fuzzy_controller(config)(0.0, 0.0)
        assert abs(left - 0.889) < 0.001 and abs(right - 0.889) < 0.001
        print('skfuzzy' in sys.modules, 'scipy' in sys.modules)
    """)
    environment = {**os.environ, "PYTHONPATH": str(REPOSITORY)}
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=REPOSITORY, env=environment, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "False"]
