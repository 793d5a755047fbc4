"""The one home of each per-sample equation, as plain scalar functions that a compiler can take too.

The plant (eqs. (1)-(3)), the integrator's update, the reference (16), the IQV and
CL laws and the metric integrands of (68) are written once, as functions over floats
and tuples of floats (no objects, no dicts, no exceptions in the arithmetic). Three
callers use exactly that source:

* the nodes' per-sample step and the offline engine, through the existing classes
  (``Plant``, ``IqvController``, ``ClController``, the trajectories,
  ``ReferenceGenerator``), which call these functions as ordinary Python;
* the campaigns' batch kernel (``iqv_metrics.offline.batch``), which compiles the
  same functions with numba when numba is installed.

``@scalar`` only records a function in ``SCALAR_FUNCTIONS``; it imports nothing, so
the nodes never import numba and their start-up does not change. The batch kernel
registers every recorded function with ``numba.extending.register_jitable`` (which
leaves the Python function itself untouched) before it compiles its loop, so a
compiled caller and a Python caller run the same function body. A function marked
here must stay in numba's nopython subset: floats, ints, bools, tuples, ``math``,
``abs``/``min``/``max``, and every function it calls marked ``@scalar`` as well.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])

#: Every function marked ``@scalar``, in definition order (the batch kernel registers them).
SCALAR_FUNCTIONS: list[Callable[..., object]] = []


def scalar(fn: F) -> F:
    """Mark ``fn`` as a shared scalar equation (returned unchanged)."""
    SCALAR_FUNCTIONS.append(fn)
    return fn
