"""Where the shipped configuration (vessels, scenarios) lives.

Order: ``$IQV_CONFIG_DIR``; the source tree's ``config/`` (a checkout);
the installed copy in ``share/iqv_vessel_sim/config`` (colcon / ros2 run).

A file may also be named ``package://PACKAGE/PATH`` (as ROS tools write it): PATH in
PACKAGE's share directory; ``package://iqv_vessel_sim/config/...`` also finds the
checkout's or ``$IQV_CONFIG_DIR``'s copy, so one params file works in both.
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
    if str(name).startswith(PACKAGE_PREFIX):
        return package_file(str(name))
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


PACKAGE_PREFIX = "package://"


def package_file(url: str) -> Path:
    """The file of ``package://PACKAGE/PATH`` (module doc); ValueError naming the URL when absent."""
    pkg, _, rel = url[len(PACKAGE_PREFIX) :].partition("/")
    if not pkg or not rel:
        raise ValueError(f"{url}: expected package://PACKAGE/PATH")
    candidates = []
    if pkg == "iqv_vessel_sim" and rel.startswith("config/"):
        try:
            candidates.append(config_dir() / rel.removeprefix("config/"))
        except ValueError:
            pass
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(pkg)) / rel)
    except Exception:  # not installed through colcon, or no such package
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise ValueError(f"{url}: not found (looked in {', '.join(str(c) for c in candidates) or 'no installed ' + pkg})")


def portable_name(path: Path, kind: str) -> str:
    """A name of ``path`` that resolves anywhere: package://iqv_vessel_sim/config/KIND/NAME for a shipped
    file, else the absolute path."""
    p = path.resolve()
    try:
        shipped = (config_dir() / kind).resolve()
    except ValueError:
        return str(p)
    if p.parent == shipped:
        return f"{PACKAGE_PREFIX}iqv_vessel_sim/config/{kind}/{p.name}"
    return str(p)


def _describe(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, (list, tuple, dict)):
        return f"a {type(value).__name__}"
    text = repr(value)
    return text if len(text) <= 60 else f"a {type(value).__name__}"
