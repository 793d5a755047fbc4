"""Open-loop manoeuvres for identification (docs/identification.md): wrench programmes bounded by the
vessel's limits, pure, beside the control laws, so that whatever drives a real boat's thrusters can run them.

Each programme gives the body wrench (tau_u N, tau_r N m) as a function of the time since
its start (s) and, for the zig-zag, of the measured heading; nothing tracks a reference.

    speed_steps     tau_u = surge * tau_u_max * (1/4, 1/2, 3/4, 1, 1/2, 0), each held ``period`` s;
                    tau_r = 0 (surge mass and the linear and quadratic surge damping)
    zigzag          tau_u = surge * tau_u_max; tau_r = +-yaw * tau_r_max, its sign changed when
                    the heading has turned ``angle`` past the heading at the start (Kempf's
                    zig-zag with the yaw moment as the rudder)
    turning_circle  tau_u = surge * tau_u_max; tau_r = 0 for one period, then +yaw * tau_r_max
                    for half the rest and -yaw * tau_r_max after (steady turns both ways)
    prbs            every ``period`` s a new random level: tau_u one of surge * tau_u_max *
                    (1/4, 1/2, 3/4, 1), tau_r one of yaw * tau_r_max * (-1, -1/2, 1/2, 1), drawn
                    with the ``seed`` (the same seed, the same programme)

``surge`` and ``yaw`` are fractions in (0, 1] of the vessel file's tau_u_max and tau_r_max,
so no programme asks for more than the limits box. A plan is a sequence of manoeuvres run
one after the other (docs/identification.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iqv_vessel_sim.model import VesselLimits
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import check_keys, load_yaml_mapping

PROGRAMMES = ("speed_steps", "zigzag", "turning_circle", "prbs")
SPEED_STEP_LEVELS = (0.25, 0.5, 0.75, 1.0, 0.5, 0.0)
PRBS_SURGE_LEVELS = (0.25, 0.5, 0.75, 1.0)
PRBS_YAW_LEVELS = (-1.0, -0.5, 0.5, 1.0)

MANOEUVRE = Block(
    "manoeuvres[i]",
    (
        Field("programme", None, "", "The wrench programme.", kind="choice", choices=PROGRAMMES, required=True),
        Field("duration", 60.0, "s", "How long the manoeuvre runs.", minimum=0.0, exclusive_minimum=True),
        Field("surge", 0.6, "1", "Surge force as a fraction of tau_u_max.", minimum=0.0, maximum=1.0),
        Field("yaw", 0.6, "1", "Yaw moment as a fraction of tau_r_max.", minimum=0.0, maximum=1.0),
        Field(
            "period",
            10.0,
            "s",
            "speed_steps: the hold of each level; turning_circle: the straight run; prbs: the hold of a level.",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        Field(
            "angle", 20.0, "deg", "zigzag: the heading change that reverses the yaw moment.", minimum=1.0, maximum=90.0
        ),
        Field("seed", 1, "", "prbs: the random levels' seed.", kind="integer", minimum=0),
    ),
)


@dataclass(frozen=True)
class Manoeuvre:
    """One programme (module doc); fractions of the limits, times in s, ``angle`` in degrees."""

    programme: str
    duration: float = 60.0
    surge: float = 0.6
    yaw: float = 0.6
    period: float = 10.0
    angle: float = 20.0
    seed: int = 1
    _levels: tuple[tuple[float, float], ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.programme == "prbs":
            rng = np.random.default_rng(self.seed)
            n = int(math.ceil(self.duration / self.period)) + 1
            surge = rng.choice(PRBS_SURGE_LEVELS, size=n)
            yaw = rng.choice(PRBS_YAW_LEVELS, size=n)
            object.__setattr__(self, "_levels", tuple(zip(surge.tolist(), yaw.tolist(), strict=True)))

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in MANOEUVRE.names}


def manoeuvre_from_dict(data: Any, where: str = "manoeuvre") -> Manoeuvre:
    """A validated manoeuvre (errors name the field)."""
    if isinstance(data, str):
        data = {"programme": data}
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected a programme name or a mapping with programme ({', '.join(PROGRAMMES)})")
    check_keys(data, required=("programme",), optional=MANOEUVRE.names, where=where)
    v = MANOEUVRE.validate(data, where)
    return Manoeuvre(**{k: v[k] for k in MANOEUVRE.names})


class Programme:
    """A plan of manoeuvres run in sequence; ``wrench(t, psi)`` is the command at time t (s)."""

    def __init__(self, plan: Sequence[Manoeuvre], limits: VesselLimits) -> None:
        if not plan:
            raise ValueError("manoeuvres: expected at least one manoeuvre")
        self.plan = tuple(plan)
        self.limits = limits
        self.starts = np.concatenate(([0.0], np.cumsum([m.duration for m in self.plan])))
        self._psi0: dict[int, float] = {}  # zig-zag: the heading at its start (rad)
        self._sign: dict[int, float] = {}  # zig-zag: the present yaw sign

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    def wrench(self, t: float, psi: float) -> tuple[float, float]:
        """(tau_u N, tau_r N m) at time t from the plan's start; psi (rad): the measured heading."""
        i = int(np.searchsorted(self.starts, t, side="right")) - 1
        if i >= len(self.plan) or t < 0.0:
            return 0.0, 0.0
        m, s = self.plan[i], t - float(self.starts[i])
        tu, tr = self.limits.tau_u_max * m.surge, self.limits.tau_r_max * m.yaw
        if m.programme == "speed_steps":
            k = min(int(s // m.period), len(SPEED_STEP_LEVELS) - 1)
            return tu * SPEED_STEP_LEVELS[k], 0.0
        if m.programme == "turning_circle":
            if s < m.period:
                return tu, 0.0
            return tu, tr if s < m.period + 0.5 * (m.duration - m.period) else -tr
        if m.programme == "prbs":
            a, b = m._levels[min(int(s // m.period), len(m._levels) - 1)]
            return tu * a, tr * b
        # zigzag: reverse the moment once the heading has turned `angle` past the start heading
        psi0 = self._psi0.setdefault(i, psi)
        sign = self._sign.setdefault(i, 1.0)
        turned = math.atan2(math.sin(psi - psi0), math.cos(psi - psi0))
        if sign * turned >= math.radians(m.angle):
            sign = self._sign[i] = -sign
        return tu, sign * tr


def plan_from_config(data: Any, where: str = "manoeuvres") -> tuple[Manoeuvre, ...]:
    """A list of manoeuvres (each a programme name or a mapping)."""
    if isinstance(data, (str, Mapping)):
        data = [data]
    if not isinstance(data, Sequence) or not data:
        raise ValueError(f"{where}: expected a non-empty list of manoeuvres")
    return tuple(manoeuvre_from_dict(d, f"{where}[{i}]") for i, d in enumerate(data))


def plan_from_file(path: str, option: str = "--plan") -> tuple[Manoeuvre, ...]:
    """The plan of a YAML file ``manoeuvres: [...]``, or the default plan for ``default``; errors name the
    option, the file and the key."""
    if path == "default":
        return DEFAULT_PLAN
    try:
        data = load_yaml_mapping(path)
        if "manoeuvres" not in data:
            raise ValueError(f"{path}: expected a mapping with manoeuvres: [...]")
        return plan_from_config(data["manoeuvres"], f"{path}: manoeuvres")
    except (ValueError, OSError) as exc:
        raise ValueError(f"{option}: {exc}") from None


#: The default plan of ``iqv-manoeuvre``: every programme, about six minutes.
DEFAULT_PLAN: tuple[Manoeuvre, ...] = (
    Manoeuvre("speed_steps", duration=60.0, surge=0.8, period=10.0),
    Manoeuvre("zigzag", duration=60.0, surge=0.5, yaw=0.7),
    Manoeuvre("turning_circle", duration=80.0, surge=0.6, yaw=0.8, period=10.0),
    Manoeuvre("prbs", duration=160.0, surge=0.9, yaw=0.9, period=4.0, seed=1),
)
