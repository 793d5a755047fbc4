"""The thruster layout of a vessel: allocation of a body wrench and the thrusters' lag (pure).

A vessel property, used on both sides of the boundary: thrust_allocator_node
(``iqv_controller``) allocates the controller's wrench for a real vessel's
driver, and the simulator (``iqv_vessel_sim.sim.plant.ThrusterPlant``) runs
the same allocation and lag when ``plant_thrusters`` is on.

Layout (``iqv_vessel_sim.model.Thruster``, body FRD): thruster i at (x_i, y_i)
pushes f_i (N) along (cos a_i, sin a_i), f_i in [-max_reverse_i, max_forward_i].
Its wrench contribution is column i of the configuration matrix B:

    X = sum cos(a_i) f_i                          surge force (N)
    Y = sum sin(a_i) f_i                          sway force (N)
    N = sum (x_i sin(a_i) - y_i cos(a_i)) f_i     yaw moment about z (down), N m

Allocation solves B f = tau for the degrees of freedom the layout can act on
(surge and yaw always; sway only when it is independent of them, e.g. with a
bow tunnel thruster). When tau is feasible the answer is exact (the closed
form f = B^+ tau, the minimum-norm one for an over-actuated layout); when it is
not, the bounded weighted least-squares problem

    min_f  (w_X e_X)^2 + (w_Y e_Y)^2 + (w_N e_N)^2 + eps |f|^2,   e = tau - B f,
    s.t.   -max_reverse_i <= f_i <= max_forward_i

is solved with ``scipy.optimize.lsq_linear``. The weights: w_X = 1 /N, w_Y =
``sway_weight`` /N and w_N = ``yaw_weight`` / l /(N m), where l is the layout's
lever arm (the largest yaw moment of one newton of thrust), so that with the
default weights 1 an error of 1 N in surge costs as much as the moment error of
1 N at the lever arm. ``yaw_weight`` > 1 prioritises heading (the IQV yaw loop)
over surge when the demand is infeasible; < 1 prioritises surge.
eps (1e-9 of the weighted scale) only makes the solution unique.

Every finite demand gives finite forces within the limits. A demand beyond
``DEMAND_CAP`` (1e6) times what the layout can reach on some axis (R_j = sum_i
|B_ji| max(max_forward_i, max_reverse_i)) is scaled down to that, its direction
kept: the answer is the saturated one of a demand a million times out of reach,
and the least-squares problem stays far inside the range of doubles (at
1e308, ``w * tau`` overflowed and the solver returned NaN).

Lag: the delivered force f_i follows the commanded c_i through the first-order
lag T_i f_i' = c_i - f_i. With c held from t_k (zero-order hold) it is, exactly,

    f_i(t_k + s) = c_i + (f_i(t_k) - c_i) exp(-s / T_i)        (T_i = 0: f_i = c_i)

(``lag_response``), and its mean over the step of length h is
c_i + (f_i(t_k) - c_i) (T_i / h) (1 - exp(-h / T_i)) (``lag_mean``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_vessel_sim.model import Thruster
from iqv_vessel_sim.schema import Block, Field


@functools.cache
def _optimize() -> Any:
    """scipy.optimize, imported by the first allocator built (0.6 s: not at import of this module,
    which campaigns and nodes without thrusters load too; not at the first saturated demand either)."""
    import scipy.optimize

    return scipy.optimize


#: relative feasibility tolerance of the closed form against the bounds
BOUND_TOL = 1e-9
REGULARISATION = 1e-9
#: a force within this fraction of the thruster's range (max_forward + max_reverse) of a limit is at it
SATURATION_TOL = 1e-9
#: a demand beyond this multiple of the layout's reach on an axis is scaled down to it (module doc)
DEMAND_CAP = 1e6


def configuration_matrix(thrusters: Sequence[Thruster]) -> NDArray[np.float64]:
    """B (3 x n): rows X, Y, N (body FRD) per newton of each thruster's thrust."""
    cols = []
    for t in thrusters:
        c, s = math.cos(t.angle), math.sin(t.angle)
        cols.append((c, s, t.x * s - t.y * c))
    return np.array(cols, dtype=float).T.reshape(3, len(thrusters))


#: The allocation's priorities (module doc): the scenario's ``plant_thrusters`` mapping and the parameters
#: yaw_weight, sway_weight of thrust_allocator_node (thruster_yaw_weight, thruster_sway_weight of the simulator).
ALLOCATOR_WEIGHTS = Block(
    "plant_thrusters",
    (
        Field(
            "yaw_weight",
            1.0,
            "1",
            "Priority of the yaw moment over surge when a demand is infeasible: > 1 keeps heading first, "
            "< 1 surge first (weight of the yaw error per lever arm).",
            minimum=1e-6,
            maximum=1e6,
        ),
        Field(
            "sway_weight",
            1.0,
            "1",
            "Weight of the sway error against surge (layouts with sway authority only); small values let a "
            "tunnel thruster help yaw at the cost of sway.",
            minimum=1e-6,
            maximum=1e6,
        ),
    ),
)


@dataclass(frozen=True)
class AllocatorWeights:
    """The priorities of an infeasible demand (module doc): yaw_weight, sway_weight (both > 0)."""

    yaw_weight: float = ALLOCATOR_WEIGHTS["yaw_weight"].default
    sway_weight: float = ALLOCATOR_WEIGHTS["sway_weight"].default

    def to_dict(self) -> dict[str, float]:
        return {"yaw_weight": self.yaw_weight, "sway_weight": self.sway_weight}


def weights_from_config(data: Any, where: str) -> AllocatorWeights:
    """A ``{yaw_weight, sway_weight}`` mapping (either optional, default 1), validated."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected true, false or a mapping with yaw_weight, sway_weight, got {data!r}")
    return AllocatorWeights(**ALLOCATOR_WEIGHTS.validate(data, where))


@dataclass(frozen=True)
class Allocation:
    """One allocation: thruster forces (N, layout order) and the wrench they give."""

    forces: tuple[float, ...]  # N
    achieved: tuple[float, float, float]  # X (N), Y (N), N (N m), body FRD: B f
    saturated: tuple[bool, ...]  # thruster i at one of its limits
    exact: bool  # achieved == demanded (within tolerance) on the allocated DOFs


class ThrustAllocator:
    """Bounded allocation for one thruster layout (see the module docstring)."""

    def __init__(self, thrusters: Sequence[Thruster], yaw_weight: float = 1.0, sway_weight: float = 1.0) -> None:
        if not thrusters:
            raise ValueError("thrusters: the vessel file has no thruster layout")
        for name, w in (("yaw_weight", yaw_weight), ("sway_weight", sway_weight)):
            if not (isinstance(w, (int, float)) and math.isfinite(w) and w > 0.0):
                raise ValueError(f"{name}: expected a number > 0, got {w!r}")
        _optimize()  # here, so that a saturated demand on a running node does not wait for the import
        self.thrusters = tuple(thrusters)
        self.names = tuple(t.name for t in self.thrusters)
        self.B = configuration_matrix(self.thrusters)
        self.lower = np.array([-t.max_reverse for t in self.thrusters])
        self.upper = np.array([t.max_forward for t in self.thrusters])
        surge_yaw = self.B[[0, 2]]
        if np.linalg.matrix_rank(surge_yaw) < 2:
            raise ValueError(
                "thrusters: the layout cannot give surge force and yaw moment independently "
                "(need e.g. two thrusters off the centre line, or one with a yaw lever arm)"
            )
        # sway is allocated only where it does not take a degree of freedom from surge and yaw
        self.sway = bool(np.linalg.matrix_rank(self.B) == 3)
        self.rows = [0, 1, 2] if self.sway else [0, 2]
        self.lever = float(np.max(np.abs(self.B[2])))
        self.yaw_weight = float(yaw_weight)
        self.sway_weight = float(sway_weight)
        weights = {0: 1.0, 1: self.sway_weight, 2: self.yaw_weight / self.lever}
        self.w = np.array([weights[i] for i in self.rows])
        self.Bw = self.w[:, None] * self.B[self.rows]
        self.pinv = np.linalg.pinv(self.B[self.rows])
        self.scale = float(np.max(np.abs(self.Bw)))
        n = len(self.thrusters)
        self._reg = math.sqrt(REGULARISATION) * self.scale * np.eye(n)
        self._A = np.vstack([self.Bw, self._reg])
        # R_j: the largest |X| (N), |Y| (N), |N| (N m) the thrusters could give on each allocated axis
        reach = np.abs(self.B[self.rows]) @ np.maximum(self.upper, -self.lower)
        self._cap = DEMAND_CAP * np.maximum(reach, 1e-300)

    @property
    def dofs(self) -> tuple[str, ...]:
        """The allocated degrees of freedom: ('surge', 'yaw') or ('surge', 'sway', 'yaw')."""
        return ("surge", "sway", "yaw") if self.sway else ("surge", "yaw")

    def allocate(self, X: float, N: float, Y: float = 0.0) -> Allocation:
        """Thruster forces for the body wrench (X N, Y N, N N m; FRD). Non-finite input: ValueError."""
        if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(N)):
            raise ValueError(f"wrench: non-finite demand X={X!r} Y={Y!r} N={N!r}")
        full = np.array([X, Y, N])
        tau = full[self.rows]
        beyond = float(np.max(np.abs(tau) / self._cap))
        if beyond > 1.0:
            tau = tau / beyond  # out of reach by more than DEMAND_CAP: the direction kept (module doc)
        f = self.pinv @ tau  # closed form: exact (minimum-norm) where the bounds allow
        span = self.upper - self.lower
        if not (np.all(f >= self.lower - BOUND_TOL * span) and np.all(f <= self.upper + BOUND_TOL * span)):
            b = np.concatenate([self.w * tau, np.zeros(len(self.thrusters))])
            f = _optimize().lsq_linear(self._A, b, bounds=(self.lower, self.upper), method="bvls", tol=1e-12).x
        f = np.clip(f, self.lower, self.upper)
        achieved = self.B @ f
        err = np.abs(achieved[self.rows] - tau)
        tol = 1e-6 * max(1.0, float(np.max(np.abs(tau))))
        fwd, rev = saturated_mask(f, self.lower, self.upper)
        saturated = tuple(bool(v) for v in fwd | rev)
        return Allocation(
            tuple(float(v) for v in f),
            (float(achieved[0]), float(achieved[1]), float(achieved[2])),
            saturated,
            bool(np.all(err <= tol)),
        )

    def envelope(self) -> dict[str, float]:
        """Largest pure surge force ahead and astern (N) and pure yaw moment (N m) of the layout.

        "Pure": the other allocated DOFs zero. Linear programmes (scipy.optimize.linprog).
        """
        out: dict[str, float] = {}
        bounds = list(zip(self.lower, self.upper, strict=True))
        for key, row, sign in (("surge_ahead", 0, -1.0), ("surge_astern", 0, 1.0), ("yaw", 2, -1.0)):
            others = [i for i in self.rows if i != row]
            res = _optimize().linprog(
                sign * self.B[row], A_eq=self.B[others], b_eq=np.zeros(len(others)), bounds=bounds, method="highs"
            )
            out[key] = abs(float(res.fun)) if res.status == 0 else 0.0
        return out


def saturated_mask(
    forces: NDArray[np.float64],
    lower: NDArray[np.float64] | np.float64,
    upper: NDArray[np.float64] | np.float64,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(at the forward limit, at the reverse limit) per force, within 1e-9 of the thruster's range.

    ``forces`` may be one allocation (n,) or a time series (k, n); ``lower`` = -max_reverse,
    ``upper`` = max_forward (N), per thruster or one thruster's scalars. The one definition of
    "saturated" (allocator, simulator, reports).
    """
    f = np.asarray(forces, dtype=float)
    tol = SATURATION_TOL * (upper - lower)
    return f >= upper - tol, f <= lower + tol


def lag_response(f0: float, commanded: float, time_constant: float, s: float) -> float:
    """Delivered force (N) s seconds after t_k with the command held, from f0 at t_k (module doc)."""
    if time_constant <= 0.0:
        return commanded
    return commanded + (f0 - commanded) * math.exp(-s / time_constant)


def lag_mean(f0: float, commanded: float, time_constant: float, h: float) -> float:
    """Mean delivered force (N) over a step of h seconds with the command held, from f0 (module doc)."""
    if time_constant <= 0.0 or h <= 0.0:
        return commanded
    return commanded + (f0 - commanded) * (time_constant / h) * -math.expm1(-h / time_constant)


class ThrusterLag:
    """First-order lag of delivered thrust, T f' = f_cmd - f, exact for f_cmd held over dt."""

    def __init__(self, thrusters: Sequence[Thruster]) -> None:
        self.time_constants = tuple(t.time_constant for t in thrusters)
        self.forces = np.zeros(len(self.time_constants))

    def step(self, commanded: Sequence[float], dt: float) -> NDArray[np.float64]:
        """Advance dt (s) with the commands held; returns the delivered forces (N)."""
        self.forces = np.array(
            [lag_response(f0, c, T, dt) for f0, c, T in zip(self.forces, commanded, self.time_constants, strict=True)]
        )
        return self.forces
