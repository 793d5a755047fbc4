"""DDS domain ids claimed on this host, so that concurrent runs never share one.

A run (a test session, or ``iqv-experiment --domain-id auto``) *claims* its domain with an
exclusive lock on a file in ``<tmp>/iqv-ros-domains/`` (``flock``: the kernel drops it when the
process ends, even on SIGKILL). Test runs and experiments use the same locks, so an experiment
started beside ``make test`` never lands on the tests' domain, nor two experiments on one.

- ``free_domain(seed)``: the first free valid id, scanning from an offset derived from ``seed``;
  claimed until the process ends.
- ``run_domain()``: a test run's domain: ``ROS_DOMAIN_ID`` when it is valid and no other live run
  holds it, else a free one (``moved()`` says why); exported to the environment so that the
  run's node processes use it.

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


def free_domain(seed: int) -> int:
    """The first id that no live process holds, scanning from (seed x STRIDE) mod POOL; claimed
    by this process until it ends. RuntimeError when every valid id is held."""
    first = (seed * STRIDE) % POOL
    for i in range(POOL):
        domain = LOWEST + (first + i) % POOL
        if claim(domain):
            return domain
    raise RuntimeError(f"no free DDS domain id in {LOWEST}-{HIGHEST}: every one is claimed in {LOCK_DIR}")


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
        domain = free_domain(wanted if wanted is not None else os.getpid())
        if wanted is not None:
            why = "held by another run on this host" if LOWEST <= wanted <= HIGHEST else "not a valid id"
            _moved.append(f"ROS_DOMAIN_ID {wanted} {why}: this run uses {domain}")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    _run.append(domain)
    return domain


def moved() -> str:
    """Why the run does not use the ROS_DOMAIN_ID it was given ('' when it does)."""
    return _moved[0] if _moved else ""
