"""On-disk cache of compiled fuzzy tables, keyed by a hash of the design.

Location: ``fuzzy.cache_dir`` if set, else ``$CACHE_DIRECTORY`` (set by systemd's
``CacheDirectory=``, writable under ``ProtectSystem=strict``), else
``$XDG_CACHE_HOME/rowpilot``, else ``~/.cache/rowpilot``. Files are ``.npz`` without pickles,
written atomically (temporary file + rename). A cache that cannot be read is rebuilt and a
cache that cannot be written is skipped with a warning: the cache never stops the service.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from firmware.config_schema import FuzzyConfig
from firmware.fuzzy_table import TABLE_FORMAT_VERSION, FuzzyTable

LOGGER = logging.getLogger(__name__)
# Fields that do not change the table.
_NOT_DESIGN = ("cache_dir",)


def design_key(config: FuzzyConfig) -> str:
    """sha256 of the canonical design (every field but the cache location) + format version."""
    design = {name: value for name, value in dataclasses.asdict(config).items()
              if name not in _NOT_DESIGN}
    canonical = json.dumps({"format": TABLE_FORMAT_VERSION, "design": design},
                           sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def cache_directory(config: FuzzyConfig, environ: Mapping[str, str] | None = None) -> Path:
    environment = os.environ if environ is None else environ
    if config.cache_dir:
        return Path(config.cache_dir).expanduser()
    systemd = environment.get("CACHE_DIRECTORY", "")
    if systemd:
        # systemd lists several directories separated by ':' when a unit names several.
        return Path(systemd.split(":")[0])
    xdg = environment.get("XDG_CACHE_HOME", "")
    if xdg:
        return Path(xdg) / "rowpilot"
    home = environment.get("HOME", "") or str(Path.home())
    return Path(home) / ".cache" / "rowpilot"


def cache_path(config: FuzzyConfig, key: str, environ: Mapping[str, str] | None = None) -> Path:
    return cache_directory(config, environ) / f"fuzzy-table-{key}.npz"


def read_cached_table(path: Path, key: str) -> FuzzyTable | None:
    """The cached table, or None when absent or unusable (logged, then rebuilt by the caller)."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as archive:
            stored_key = str(archive["design_key"])
            table = FuzzyTable(
                position_axis=np.array(archive["position_axis"], dtype=np.float64),
                orientation_axis=np.array(archive["orientation_axis"], dtype=np.float64),
                left=np.array(archive["left"], dtype=np.float64),
                right=np.array(archive["right"], dtype=np.float64),
                main_diagonal=np.array(archive["main_diagonal"]),
                design_key=stored_key)
        if stored_key != key:
            raise ValueError(f"design key {stored_key[:12]} does not match {key[:12]}")
        table.check()
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        LOGGER.warning("fuzzy table cache %s is unusable (%s); compiling it again", path, error)
        return None
    return table


def write_cached_table(path: Path, table: FuzzyTable) -> bool:
    """Write atomically; on failure log a warning and return False (the table stays in memory)."""
    temporary: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=".fuzzy-table-", suffix=".tmp",
                                             dir=path.parent)
        with os.fdopen(handle, "wb") as stream:
            np.savez(stream, position_axis=table.position_axis,
                     orientation_axis=table.orientation_axis, left=table.left,
                     right=table.right, main_diagonal=table.main_diagonal,
                     design_key=np.array(table.design_key))
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
        temporary = None
    except OSError as error:
        LOGGER.warning("cannot write the fuzzy table cache %s (%s); keeping it in memory only",
                       path, error)
        return False
    finally:
        if temporary is not None:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
    return True
