"""The DDS domain of a test run, unique on the host even when several runs go at once.

Every test of a run uses the run's domain (``ROS_DOMAIN_ID``; each test stops its nodes before
the next starts), so two runs on one host must never have the same one: ``make test`` derives
it from its process id (two runs can still draw the same), engineers and CI give their own.
The run *claims* its domain with an exclusive lock on a file in ``<tmp>/iqv-ros-domains/``
(``flock``: the kernel drops it when the process ends, even on SIGKILL). A run whose
``ROS_DOMAIN_ID`` another live run holds, or that has none, takes the first free id of the
valid ones, scanning from an offset derived from its ``ROS_DOMAIN_ID`` (or its process id),
and exports it, so that its tests and their node processes use it.

Valid ids: 1-232. 0 is ROS's default (other software on the host), and Fast DDS maps domain d to
UDP ports 7400 + 250 d + 10 + 2 participant-id: above 232 the ports pass 65535.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

LOWEST, HIGHEST = 1, 232
POOL = HIGHEST - LOWEST + 1
#: Coprime with POOL (232 = 8 x 29): runs whose ROS_DOMAIN_ID collide scan from far-apart places.
STRIDE = 37
#: IQV_DOMAIN_LOCK_DIR moves it (tests of this module, with their own set of locks)
LOCK_DIR = Path(os.environ.get("IQV_DOMAIN_LOCK_DIR") or Path(tempfile.gettempdir()) / "iqv-ros-domains")

_held: dict[int, IO[bytes]] = {}  # claimed ids -> their open lock files (the locks live as long as these)
_run: list[int] = []  # this run's domain, once claimed
_moved: list[str] = []  # why the run does not use the ROS_DOMAIN_ID it was given, if it does not


def claim(domain: int) -> bool:
    """Lock ``domain`` for this process; False when another live process holds it."""
    if domain in _held:
        return True
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    f = open(LOCK_DIR / f"domain-{domain}.lock", "ab")  # kept open: the lock lives with it
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return False
    _held[domain] = f
    return True


def run_domain() -> int:
    """This run's domain: ROS_DOMAIN_ID when it is valid and no other run holds it, else a free one;
    claimed until the run ends and exported to the environment."""
    if _run:
        return _run[0]
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    wanted = int(text) if text.isdigit() else None
    if wanted is not None and LOWEST <= wanted <= HIGHEST and claim(wanted):
        domain = wanted
    else:
        seed = wanted if wanted is not None else os.getpid()
        first = (seed * STRIDE) % POOL
        free = next((d for d in (LOWEST + (first + i) % POOL for i in range(POOL)) if claim(d)), None)
        if free is None:
            raise RuntimeError(f"no free DDS domain id in {LOWEST}-{HIGHEST}: every one is claimed in {LOCK_DIR}")
        domain = free
        if wanted is not None:
            why = "held by another run on this host" if LOWEST <= wanted <= HIGHEST else "not a valid id"
            _moved.append(f"ROS_DOMAIN_ID {wanted} {why}: this run uses {domain}")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    _run.append(domain)
    return domain


def moved() -> str:
    """Why the run does not use the ROS_DOMAIN_ID it was given ('' when it does)."""
    return _moved[0] if _moved else ""
