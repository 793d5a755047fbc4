"""The command-line options the lab's commands share, declared once.

- ``--set KEY=VALUE`` (repeatable): a scenario override, as ``iqv_metrics.scenario.load_scenario``
  takes it (iqv-offline, iqv-metrics, iqv-analyze, iqv-experiment);
- ``--workers N`` / ``--scheduler ADDRESS``: where the runs go, a local Dask cluster of N workers
  (0: this process, no Dask) or an existing scheduler (iqv-campaign run, iqv-tune).

And the exit of a command that loaded the batch kernel (``exit_code``).
"""

from __future__ import annotations

import argparse
import gc
import os

SCHEDULER_HELP = "address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786"


def add_set_option(parser: argparse.ArgumentParser, help: str = "override a scenario key (repeatable)") -> None:
    """``--set KEY=VALUE`` into ``args.sets`` (a list, in command-line order)."""
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help=help)


#: ``--workers``' help where the workers are always processes
WORKERS_HELP = "worker processes of the local Dask cluster (0: in this process, no Dask); default: cores"


def add_cluster_options(parser: argparse.ArgumentParser, workers_help: str = WORKERS_HELP) -> None:
    """``--workers`` (default: the machine's cores) and ``--scheduler``."""
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help=workers_help)
    parser.add_argument("--scheduler", help=SCHEDULER_HELP)


def check_cluster_options(args: argparse.Namespace) -> str:
    """ValueError naming ``--workers`` or ``--scheduler`` when off; else where the runs go, in words."""
    if args.workers < 0:
        raise ValueError(f"--workers: expected >= 0, got {args.workers}")
    if args.scheduler is not None and not args.scheduler.strip():
        raise ValueError("--scheduler: expected an address such as tcp://HOST:8786")
    if args.scheduler:
        return f"the Dask scheduler {args.scheduler}"
    return "1 process (no Dask)" if args.workers == 0 else f"{args.workers} Dask worker processes"


def exit_code(code: int) -> int:
    """``code``, with every object alive now moved out of the garbage collector's reach (gc.freeze), for a
    command about to exit: the interpreter's collections at exit then skip the objects of numba, LLVM
    and Dask (0.3-1 s of a campaign's exit on this machine; 0.04 s frozen). They are still freed by
    their reference counts, and every file the command wrote is closed by then. Only for the programs'
    entry points: a caller that goes on (a test calling main) keeps its collector as it was."""
    gc.freeze()
    return code
