"""Recorded runs as the fit reads them: odometry and applied wrench on one uniform time grid.

``load_record`` reads a recording (MCAP, ``iqv_metrics.bag.reader``): ``odom``
(nav_msgs/Odometry, any frame convention, turned into NED/FRD by the project's
decoders) and the wrench that acted, ``wrench_applied`` (geometry_msgs/WrenchStamped;
``wrench_cmd`` when a recording has no applied wrench). The odometry is put on a
uniform grid at its median sample period (linear interpolation, heading unwrapped);
the wrench is held from its stamp to the next (zero-order hold, what the plant and
the thrusters do), so ``tau[k]`` is the wrench that acts over [t_k, t_k+1).

With a thruster layout (``load_record(..., thrusters=...)``) the wrench is rebuilt instead from
the per-thruster commands ``thrusters/<name>/cmd`` through the thruster model
(``identification.thrust``): ``tau[k]`` is then the mean wrench the thrusters delivered over
[t_k, t_k+1), their lag included (``Record.delivered``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.bag.reader import Recording, RecordingReadError, read_recording
from iqv_metrics.identification.thrust import delivered_wrench, recorded_thruster_topics, thruster_commands
from iqv_vessel_sim.model import Thruster
from iqv_vessel_sim.ros.conversions import NS_PER_S, decode_odometry, decode_wrench
from iqv_vessel_sim.thrusters import lag_mean, lag_response

FloatArray = NDArray[np.float64]
#: wrench topics in the order they are looked for
WRENCH_TOPICS = ("wrench_applied", "wrench_cmd")
#: fewest odometry samples a recording must hold to be fitted
MIN_SAMPLES = 50


@dataclass(frozen=True)
class Record:
    """A run on a uniform grid: t (s), eta = (x, y, psi) NED (m, m, rad), nu = (u, v, r) FRD
    (m/s, m/s, rad/s), tau = (tau_u, tau_r) (N, N m) acting over [t_k, t_k+1); ``delivered``: tau is the
    thrust the thrusters delivered (their lag in it, rebuilt from the per-thruster commands), not a command."""

    name: str
    t: FloatArray
    eta: FloatArray  # (N, 3), psi unwrapped
    nu: FloatArray  # (N, 3)
    tau: FloatArray  # (N, 2)
    delivered: bool = False

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def part(self, start: int, stop: int) -> Record:
        sl = slice(start, stop)
        return Record(self.name, self.t[sl], self.eta[sl], self.nu[sl], self.tau[sl], self.delivered)

    def split(self, holdout: float) -> tuple[Record, Record | None]:
        """(the first 1 - holdout of the run for the fit, the rest for validation; None if holdout is 0)."""
        if holdout <= 0.0:
            return self, None
        cut = int(round(len(self) * (1.0 - holdout)))
        return self.part(0, cut), self.part(cut, len(self))


def odometry_grid(name: str, t: FloatArray, eta: FloatArray, nu: FloatArray) -> tuple[FloatArray, ...]:
    """(grid, eta, nu): the odometry interpolated onto a uniform grid at its median period (heading unwrapped)."""
    t = np.asarray(t, dtype=float)
    if len(t) < MIN_SAMPLES:
        raise ValueError(f"{name}: odom: expected at least {MIN_SAMPLES} samples, got {len(t)}")
    order = np.argsort(t, kind="stable")
    t, eta, nu = t[order], np.asarray(eta, dtype=float)[order], np.asarray(nu, dtype=float)[order]
    keep = np.concatenate(([True], np.diff(t) > 0.0))  # a stamp received twice is kept once
    t, eta, nu = t[keep], eta[keep], nu[keep]
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        raise ValueError(f"{name}: odom: stamps do not advance")
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    grid = t[0] + dt * np.arange(n)
    eta = eta.copy()
    eta[:, 2] = np.unwrap(eta[:, 2])
    eta_g = np.column_stack([np.interp(grid, t, eta[:, j]) for j in range(3)])
    nu_g = np.column_stack([np.interp(grid, t, nu[:, j]) for j in range(3)])
    return grid, eta_g, nu_g


def record_from_arrays(
    name: str, t: FloatArray, eta: FloatArray, nu: FloatArray, t_tau: FloatArray, tau: FloatArray
) -> Record:
    """A Record on the odometry's median period: odometry interpolated, wrench held (module doc)."""
    grid, eta_g, nu_g = odometry_grid(name, t, eta, nu)
    n, dt = len(grid), float(grid[1] - grid[0])
    t_tau = np.asarray(t_tau, dtype=float)
    if len(t_tau) == 0:
        raise ValueError(f"{name}: wrench: no samples")
    o = np.argsort(t_tau, kind="stable")
    t_tau, tau = t_tau[o], np.asarray(tau, dtype=float)[o]
    idx = np.searchsorted(t_tau, grid + 1e-6 * dt, side="right") - 1  # the last wrench stamped at or before t_k
    first = int(np.searchsorted(idx, 0))  # grid points before the first wrench are left out
    if first >= n - MIN_SAMPLES:
        raise ValueError(f"{name}: wrench: fewer than {MIN_SAMPLES} odometry samples after the first wrench")
    tau_g = tau[np.maximum(idx, 0)]
    return Record(name, grid[first:] - grid[first], eta_g[first:], nu_g[first:], tau_g[first:])


def record_from_thrusters(
    name: str,
    t: FloatArray,
    eta: FloatArray,
    nu: FloatArray,
    thrusters: tuple[Thruster, ...],
    commands: list[FloatArray],
    deadband: float = 0.0,
) -> Record:
    """A Record whose wrench is what the thrusters delivered (``thrust.delivered_wrench``); ``commands``: per
    thruster (k, 2) rows of (time s, force N). The grid starts once every thruster has had a command."""
    grid, eta_g, nu_g = odometry_grid(name, t, eta, nu)
    start = max(float(c[0, 0]) for c in commands)
    first = int(np.searchsorted(grid, start - 1e-9))
    if first >= len(grid) - MIN_SAMPLES:
        raise ValueError(f"{name}: thrusters: fewer than {MIN_SAMPLES} odometry samples after the first commands")
    grid, eta_g, nu_g = grid[first:], eta_g[first:], nu_g[first:]
    tau = delivered_wrench(thrusters, grid, [c[:, 0] for c in commands], [c[:, 1] for c in commands], deadband)
    return Record(name, grid - grid[0], eta_g, nu_g, tau, delivered=True)


def _odometry(rec: Recording, p: Path, latency: float) -> FloatArray:
    """Rows (t s, x, y, psi, u, v, r) NED/FRD of the recording's odom, stamps moved back by ``latency``."""
    odom_topic = rec.find_topic("odom")
    if odom_topic is None:
        raise ValueError(f"{p}: no odom topic (nav_msgs/Odometry); topics: {', '.join(rec.topic_types()) or 'none'}")
    rows, bad = [], 0
    for _, msg in rec.decoded(odom_topic):
        try:
            o = decode_odometry(msg)
        except ValueError:
            bad += 1
            continue
        rows.append((o.stamp_ns / NS_PER_S - latency, o.x, o.y, o.psi, o.u, o.v, o.r))
    if not rows:
        raise ValueError(f"{p}: {odom_topic}: no decodable odometry ({bad} messages rejected)")
    return np.array(rows)


def load_record(
    path: str | Path,
    latency: float = 0.0,
    thrusters: tuple[Thruster, ...] = (),
    layout: str = "the layout",
    deadband: float = 0.0,
) -> Record:
    """The Record of one recording; ValueError naming the file and what it lacks.

    ``latency`` (s): how late the odometry is stamped (a driver that stamps on arrival); its stamps are
    moved back by it, so the pose and twist line up with the wrench that caused them. ``thrusters``: rebuild
    the wrench from the per-thruster commands of this layout (``layout``: where it came from, for the
    messages; ``deadband`` N, the thrusters' dead zone) instead of reading a recorded wrench."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such recording")
    try:
        rec = read_recording(p)
    except (RecordingReadError, OSError, ValueError) as exc:
        raise ValueError(f"{p}: not a readable recording ({exc})") from None
    odom = _odometry(rec, p, latency)
    if thrusters:
        commands = thruster_commands(rec, p, thrusters, layout)
        return record_from_thrusters(p.name, odom[:, 0], odom[:, 1:4], odom[:, 4:7], thrusters, commands, deadband)
    wrench_topic = next((w for w in (rec.find_topic(n) for n in WRENCH_TOPICS) if w is not None), None)
    if wrench_topic is None:
        cmds = recorded_thruster_topics(rec)
        hint = f"; it has {', '.join(cmds)}: --thrusters VESSEL fits from the per-thruster commands" if cmds else ""
        raise ValueError(f"{p}: no {' or '.join(WRENCH_TOPICS)} topic (geometry_msgs/WrenchStamped){hint}")
    wrench = []
    for _, msg in rec.decoded(wrench_topic):
        try:
            w = decode_wrench(msg)
        except ValueError:
            continue
        wrench.append((w.stamp_ns / NS_PER_S, w.tau_u, w.tau_r))
    if not wrench:
        raise ValueError(f"{p}: {wrench_topic}: no decodable wrench")
    w_arr = np.array(wrench)
    return record_from_arrays(p.name, odom[:, 0], odom[:, 1:4], odom[:, 4:7], w_arr[:, 0], w_arr[:, 1:3])


def lagged_input(tau: FloatArray, dt: float, time_constant: float) -> FloatArray:
    """The mean over each step of a first-order lag T f' = c - f driven by the held commands c (N, N m).

    The thrusters' lag of the simulator (``iqv_vessel_sim.thrusters.lag_mean``, ``lag_response``), started
    at 0: tau[k] held over [t_k, t_k+1) gives its mean there. T = 0 returns ``tau``."""
    if time_constant <= 0.0:
        return tau
    out = np.empty_like(tau)
    for j in range(tau.shape[1]):
        f = 0.0
        for k, c in enumerate(tau[:, j].tolist()):
            out[k, j] = lag_mean(f, c, time_constant, dt)
            f = lag_response(f, c, time_constant, dt)
    return out


def acting_wrench(rec: Record, input_lag: float) -> FloatArray:
    """The wrench that drives the model over each step: a delivered one as it is, a commanded one through
    the input lag (s)."""
    return rec.tau if rec.delivered else lagged_input(rec.tau, rec.dt, input_lag)
