"""Recorded runs as the fit reads them: odometry and applied wrench on one uniform time grid.

``load_record`` reads a recording (MCAP, ``iqv_metrics.bag.reader``): ``odom``
(nav_msgs/Odometry, any frame convention, turned into NED/FRD by the project's
decoders) and the wrench that acted, ``wrench_applied`` (geometry_msgs/WrenchStamped;
``wrench_cmd`` when a recording has no applied wrench). The odometry is put on a
uniform grid at its median sample period (linear interpolation, heading unwrapped);
the wrench is held from its stamp to the next (zero-order hold, what the plant and
the thrusters do), so ``tau[k]`` is the wrench that acts over [t_k, t_k+1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.bag.reader import RecordingReadError, read_recording
from iqv_vessel_sim.ros.conversions import NS_PER_S, decode_odometry, decode_wrench

FloatArray = NDArray[np.float64]
#: wrench topics in the order they are looked for
WRENCH_TOPICS = ("wrench_applied", "wrench_cmd")
#: fewest odometry samples a recording must hold to be fitted
MIN_SAMPLES = 50


@dataclass(frozen=True)
class Record:
    """A run on a uniform grid: t (s), eta = (x, y, psi) NED (m, m, rad), nu = (u, v, r) FRD
    (m/s, m/s, rad/s), tau = (tau_u, tau_r) (N, N m) acting over [t_k, t_k+1)."""

    name: str
    t: FloatArray
    eta: FloatArray  # (N, 3), psi unwrapped
    nu: FloatArray  # (N, 3)
    tau: FloatArray  # (N, 2)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def __len__(self) -> int:
        return len(self.t)

    def part(self, start: int, stop: int) -> Record:
        return Record(self.name, self.t[start:stop], self.eta[start:stop], self.nu[start:stop], self.tau[start:stop])

    def split(self, holdout: float) -> tuple[Record, Record | None]:
        """(the first 1 - holdout of the run for the fit, the rest for validation; None if holdout is 0)."""
        if holdout <= 0.0:
            return self, None
        cut = int(round(len(self) * (1.0 - holdout)))
        return self.part(0, cut), self.part(cut, len(self))


def record_from_arrays(
    name: str, t: FloatArray, eta: FloatArray, nu: FloatArray, t_tau: FloatArray, tau: FloatArray
) -> Record:
    """A Record on the odometry's median period: odometry interpolated, wrench held (module doc)."""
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


def load_record(path: str | Path, latency: float = 0.0) -> Record:
    """The Record of one recording; ValueError naming the file and what it lacks.

    ``latency`` (s): how late the odometry is stamped (a driver that stamps on arrival); its stamps are
    moved back by it, so the pose and twist line up with the wrench that caused them."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such recording")
    try:
        rec = read_recording(p)
    except (RecordingReadError, OSError, ValueError) as exc:
        raise ValueError(f"{p}: not a readable recording ({exc})") from None
    odom_topic = rec.find_topic("odom")
    if odom_topic is None:
        raise ValueError(f"{p}: no odom topic (nav_msgs/Odometry); topics: {', '.join(rec.topic_types()) or 'none'}")
    wrench_topic = next((w for w in (rec.find_topic(n) for n in WRENCH_TOPICS) if w is not None), None)
    if wrench_topic is None:
        raise ValueError(f"{p}: no {' or '.join(WRENCH_TOPICS)} topic (geometry_msgs/WrenchStamped)")
    rows, bad = [], 0
    for _, msg in rec.decoded(odom_topic):
        try:
            o = decode_odometry(msg)
        except ValueError:
            bad += 1
            continue
        rows.append((o.stamp_ns / NS_PER_S - latency, o.x, o.y, o.psi, o.u, o.v, o.r))
    wrench = []
    for _, msg in rec.decoded(wrench_topic):
        try:
            w = decode_wrench(msg)
        except ValueError:
            bad += 1
            continue
        wrench.append((w.stamp_ns / NS_PER_S, w.tau_u, w.tau_r))
    if not rows:
        raise ValueError(f"{p}: {odom_topic}: no decodable odometry ({bad} messages rejected)")
    if not wrench:
        raise ValueError(f"{p}: {wrench_topic}: no decodable wrench")
    a, w_arr = np.array(rows), np.array(wrench)
    return record_from_arrays(p.name, a[:, 0], a[:, 1:4], a[:, 4:7], w_arr[:, 0], w_arr[:, 1:3])


def lagged_input(tau: FloatArray, dt: float, time_constant: float) -> FloatArray:
    """The mean over each step of a first-order lag T f' = c - f driven by the held commands c (N, N m).

    The thrusters' lag (iqv_vessel_sim.thrusters): f(t_k + s) = c_k + (f_k - c_k) exp(-s/T), started at 0;
    its mean over [t_k, t_k+1) is c_k + (f_k - c_k) T/dt (1 - exp(-dt/T)). T = 0 returns ``tau``."""
    if time_constant <= 0.0:
        return tau
    a = math.exp(-dt / time_constant)
    g = time_constant / dt * (1.0 - a)
    out = np.empty_like(tau)
    f = np.zeros(tau.shape[1])
    for k in range(len(tau)):
        c = tau[k]
        out[k] = c + (f - c) * g
        f = c + (f - c) * a
    return out
