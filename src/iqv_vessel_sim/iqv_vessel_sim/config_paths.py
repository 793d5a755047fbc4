"""Where the shipped configuration (vessels, scenarios) lives.

Order: ``$IQV_CONFIG_DIR``; the source tree's ``config/`` (a checkout);
the installed copy in ``share/iqv_vessel_sim/config`` (colcon / ros2 run).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path


def config_dir() -> Path:
    env = os.environ.get("IQV_CONFIG_DIR")
    if env:
        return Path(env)
    return _installed_config_dir()


@functools.cache
def _installed_config_dir() -> Path:
    """The checkout's or the installation's config/ (looked up once per process: it does not move)."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "config" / "vessels"
        if candidate.is_dir() and (parent / "colcon.meta").is_file():
            return parent / "config"
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("iqv_vessel_sim")) / "config"
    except Exception:  # not installed through colcon
        pass
    raise ValueError("configuration directory not found: set IQV_CONFIG_DIR to the project's config/ folder")


def resolve_config_file(name: str | os.PathLike[str], kind: str, relative_to: Path | None = None) -> Path:
    """Resolve a vessel/scenario file name: as given, next to ``relative_to``, or in config/<kind>/.

    A directory where a file is expected is reported as such, not as a missing file.
    """
    if isinstance(name, bool) or not isinstance(name, (str, os.PathLike)) or not str(name).strip():
        raise ValueError(f"{kind} file: expected a file name (a string), got {_describe(name)}")
    p = Path(name)
    if p.is_absolute():
        return p
    candidates = []
    if relative_to is not None:
        candidates.append(relative_to / p)
    candidates.append(Path.cwd() / p)
    try:
        candidates.append(config_dir() / kind / p)
    except ValueError:
        pass
    for c in candidates:
        if c.is_file():
            return c
    for c in candidates:
        if c.is_dir():
            raise ValueError(f"{name}: {c} is a directory, expected a {kind} file (YAML)")
    raise ValueError(f"{name}: {kind} file not found (looked in {', '.join(str(c.parent) for c in candidates)})")


def _describe(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, (list, tuple, dict)):
        return f"a {type(value).__name__}"
    text = repr(value)
    return text if len(text) <= 60 else f"a {type(value).__name__}"
