"""The wrench that acted, rebuilt from recorded per-thruster commands through the vessel's thruster model.

A boat driven through thrust_allocator_node records each thruster's force command on
``thrusters/<name>/cmd`` (std_msgs/Float64, N, along the thruster's direction; docs/real-vessel.md).
The commands carry no stamp: each acts from the time the recorder received it (its log time)
until the next, as a driver applies them. Through the thruster model of the vessel file's layout
(``iqv_vessel_sim.thrusters``, the one the allocator and the simulator use):

- the force curve: the command is the force, bounded by the thruster's range
  [-max_reverse, max_forward] (a driver clips a command beyond it), and, with a dead zone
  (``deadband`` N, the simulator's ``thruster_deadband``: ``iqv_vessel_sim.sim.plant.deadband``),
  none where the command is smaller than it;
- the lag: the delivered force follows the held command through T_i f_i' = c_i - f_i, from
  idle (0 N) at the first command; its exact value and mean over each piece
  (``lag_response``, ``lag_mean``) between the command changes and the odometry's grid points;
- the geometry: the delivered forces give (X, Y, N) = B f (``configuration_matrix``).

``delivered_wrench`` gives the mean (tau_u, tau_r) = (X, N) over each grid step [t_k, t_k+1),
the thrusters' lag already in it (so the fit puts no input lag on top). The sway force Y of the
layout is not part of the 3-DOF fit (tau_v = 0; the allocator asks the thrusters for none).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_vessel_sim.model import Thruster
from iqv_vessel_sim.sim.plant import deadband as dead_zone
from iqv_vessel_sim.thrusters import configuration_matrix, lag_mean, lag_response

FloatArray = NDArray[np.float64]
#: the allocator's topic of thruster ``name`` (thrust_allocator_node's default ``thruster_topic``)
THRUSTER_TOPIC = "thrusters/{name}/cmd"
THRUSTER_TYPE = "std_msgs/msg/Float64"


def thruster_topic(name: str) -> str:
    return THRUSTER_TOPIC.format(name=name)


class _HeldLag:
    """One thruster's delivered force f (N) from time t (s), the command c in effect, the next command j."""

    def __init__(
        self, thruster: Thruster, times: FloatArray, commands: FloatArray, t0: float, deadband: float = 0.0
    ) -> None:
        self.T = thruster.time_constant
        self.times = np.asarray(times, dtype=float)
        cmd = np.array([dead_zone(float(c), deadband) for c in np.asarray(commands, dtype=float)])
        self.cmd = np.clip(cmd, -thruster.max_reverse, thruster.max_forward)
        self.t = min(t0, float(self.times[0])) if len(self.times) else t0
        self.f, self.c, self.j = 0.0, 0.0, 0  # idle before the first command

    def advance(self, b: float) -> float:
        """Integrate from t to b (s), the commands taking effect on the way; the area of f (N s)."""
        area, n = 0.0, len(self.times)
        while True:
            while self.j < n and self.times[self.j] <= self.t:
                self.c = float(self.cmd[self.j])
                self.j += 1
            nxt = min(float(self.times[self.j]), b) if self.j < n else b
            h = nxt - self.t
            if h > 0.0:
                area += lag_mean(self.f, self.c, self.T, h) * h
                self.f = lag_response(self.f, self.c, self.T, h)
            self.t = nxt
            if nxt >= b:
                return area


def delivered_forces(
    thruster: Thruster, grid: FloatArray, times: FloatArray, commands: FloatArray, deadband: float = 0.0
) -> FloatArray:
    """Mean delivered force (N) of one thruster over each [grid_k, grid_k+1) (the last entry: 0).

    ``times`` (s, increasing): when each command (N) took effect; before the first the thruster
    is idle. Exact for commands held between their times (module doc)."""
    lag = _HeldLag(thruster, times, commands, float(grid[0]), deadband)
    lag.advance(float(grid[0]))  # the commands before the grid: their lag up to grid_0
    out = np.zeros(len(grid))
    for k in range(len(grid) - 1):
        a, b = float(grid[k]), float(grid[k + 1])
        out[k] = lag.advance(b) / (b - a)
    return out


def delivered_wrench(
    thrusters: Sequence[Thruster],
    grid: FloatArray,
    times: Sequence[FloatArray],
    commands: Sequence[FloatArray],
    deadband: float = 0.0,
) -> FloatArray:
    """(N, 2): the mean (tau_u N, tau_r N m) the thrusters delivered over each grid step (module doc)."""
    rows = zip(thrusters, times, commands, strict=True)
    forces = np.column_stack(
        [delivered_forces(th, grid, np.asarray(ti), np.asarray(ci), deadband) for th, ti, ci in rows]
    )
    B = configuration_matrix(thrusters)
    return np.column_stack([forces @ B[0], forces @ B[2]])


def recorded_thruster_topics(rec: Any) -> list[str]:
    """The recording's topics named like the allocator's thruster commands (``thrusters/<name>/cmd``, in any
    namespace)."""
    return sorted(t for t in rec.topic_types() if "/thrusters/" in "/" + t.strip("/") and t.endswith("/cmd"))


def thruster_commands(rec: Any, path: Path, thrusters: Sequence[Thruster], where: str) -> list[FloatArray]:
    """Per thruster of the layout, (k, 2) rows of (log time s, command N) from the recording ``rec``.

    ValueError naming what is expected: the layout's topics, all of them and no others, of type Float64
    (``where``: the option or file that gave the layout)."""
    names = [t.name for t in thrusters]
    types = rec.topic_types()
    recorded = recorded_thruster_topics(rec)
    expected = ", ".join(thruster_topic(n) for n in names)
    if not recorded:
        raise ValueError(
            f"{path}: no per-thruster command topics; expected {expected} ({THRUSTER_TYPE}, "
            f"the layout of {where}), as thrust_allocator_node publishes them"
        )
    found = {n: rec.find_topic(thruster_topic(n)) for n in names}
    missing = [thruster_topic(n) for n, topic in found.items() if topic is None]
    extra = [t for t in recorded if t not in found.values()]
    if missing or extra:
        raise ValueError(
            f"{path}: the thruster commands do not match the layout of {where}: expected {expected}; "
            f"the recording has {', '.join(recorded)}"
            + (f" (missing {', '.join(missing)})" if missing else "")
            + (f" (not in the layout: {', '.join(extra)})" if extra else "")
        )
    out = []
    for name in names:
        topic = found[name]
        assert topic is not None
        if types[topic].replace("/msg/", "/") != THRUSTER_TYPE.replace("/msg/", "/"):
            raise ValueError(f"{path}: {topic}: expected {THRUSTER_TYPE}, got {types[topic] or 'no schema'}")
        rows = [(raw.log_time * 1e-9, float(msg.data)) for raw, msg in rec.decoded(topic)]
        rows = [r for r in rows if np.isfinite(r[1])]  # a driver refuses a non-finite command: the last one holds
        if not rows:
            raise ValueError(f"{path}: {topic}: no finite command")
        a = np.array(rows)
        out.append(a[np.argsort(a[:, 0], kind="stable")])
    return out
