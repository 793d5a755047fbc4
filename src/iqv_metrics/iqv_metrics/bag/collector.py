"""The garbage collector paused while a file is read into objects that all stay alive (bag.reader)."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector off while a file's records or messages are read into objects that all
    stay alive: a collection then frees nothing and only scans the growing heap again. Reading a 500 s
    run's series from its 32 MB file (50,021 messages): 5.1-5.5 s with the collector, 2.5-2.6 s paused
    (docs/performance.md). Nested uses leave it as the outermost found it; frozen objects stay frozen."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            if gc.get_freeze_count() == 0:
                # what was read, to the oldest generation without a scan (freeze, then unfreeze: two list
                # splices); else the first collections after this one would each scan all of it again
                gc.freeze()
                gc.unfreeze()
            gc.enable()
