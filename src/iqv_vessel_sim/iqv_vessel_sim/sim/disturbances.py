"""External disturbances: the body-frame forces f_E of eq. (2) (the current lives in ``iqv_vessel_sim.current``).

Configuration (the ``disturbance`` block of a scenario):

    type: none
    type: constant            # eq. (64)
    f_u: 12.0                 # N
    f_v: -1.5                 # N
    f_r: 2.0                  # N m
    type: sinusoids           # eqs. (65)-(67), general form
    f_u: {bias: 2.0, terms: [{amplitude: 1.5, omega: 0.3, function: sin},
                             {amplitude: 0.5, omega: 0.2, function: cos}]}
    ...

Each axis of ``sinusoids`` is bias + sum(amplitude * function(omega t + phase)).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..scalar import scalar
from ..schema import Block, Field

AXES = ("f_u", "f_v", "f_r")
#: Unit of each axis of f_E (body frame).
AXIS_UNITS = {"f_u": "N", "f_v": "N", "f_r": "N m"}
AXIS_MEANING = {"f_u": "surge force", "f_v": "sway force", "f_r": "yaw moment"}
DISTURBANCE_TYPES = ("none", "constant", "sinusoids")

_TYPE = Field(
    "type",
    None,
    "",
    "none; constant: f_E = [f_u, f_v, f_r], eq. (64); sinusoids: each axis bias + sum of sinusoids, (65)-(67).",
    kind="choice",
    choices=DISTURBANCE_TYPES,
    required=True,
)
#: disturbance.type: constant.
DISTURBANCE_CONSTANT = Block(
    "disturbance (type: constant)",
    (_TYPE, *(Field(a, 0.0, AXIS_UNITS[a], f"Constant body-frame {AXIS_MEANING[a]}.") for a in AXES)),
)
#: One term of a sinusoids axis: amplitude * function(omega t + phase).
SINUSOID_TERM = Block(
    "terms[i]",
    (
        Field("amplitude", None, "N or N m", "Amplitude (the axis's unit).", required=True),
        Field("omega", None, "rad/s", "Angular frequency.", minimum=0.0, required=True),
        Field("phase", 0.0, "rad", "Phase at t = 0."),
        Field("function", "sin", "", "sin or cos.", kind="choice", choices=("sin", "cos")),
    ),
)
#: One axis of disturbance.type: sinusoids.
SINUSOID_AXIS = Block(
    "f_u, f_v, f_r",
    (
        Field("bias", 0.0, "N or N m", "Constant part (the axis's unit)."),
        Field("terms", (), "", "Sinusoid terms added to the bias.", kind="list", block=SINUSOID_TERM),
    ),
)
#: disturbance.type: sinusoids.
DISTURBANCE_SINUSOIDS = Block(
    "disturbance (type: sinusoids)",
    (
        _TYPE,
        *(
            Field(
                a,
                None,
                AXIS_UNITS[a],
                f"Body-frame {AXIS_MEANING[a]}: bias + sum of terms (absent: 0).",
                kind="block",
                block=SINUSOID_AXIS,
            )
            for a in AXES
        ),
    ),
)


@dataclass(frozen=True)
class SinusoidTerm:
    amplitude: float  # N or N m
    omega: float  # rad/s
    phase: float = 0.0  # rad
    function: str = "sin"  # "sin" or "cos"

    def __call__(self, t: float) -> float:
        return sinusoid(self.amplitude, self.omega, self.phase, self.function == "sin", t)


@scalar
def sinusoid(amplitude: float, omega: float, phase: float, is_sin: bool, t: float) -> float:
    """amplitude * sin(omega t + phase), or cos (N or N m)."""
    arg = omega * t + phase
    return amplitude * (math.sin(arg) if is_sin else math.cos(arg))


@dataclass(frozen=True)
class AxisSignal:
    bias: float
    terms: tuple[SinusoidTerm, ...] = ()

    def __call__(self, t: float) -> float:
        total = self.bias
        for term in self.terms:
            total += term(t)
        return total


@dataclass(frozen=True)
class BodyDisturbance:
    """f_E(t) = [f_u, f_v, f_r] in the body frame (N, N, N m)."""

    kind: str
    f_u: AxisSignal
    f_v: AxisSignal
    f_r: AxisSignal

    def __post_init__(self) -> None:
        object.__setattr__(self, "_evaluate", _compile(self))

    @property
    def is_constant(self) -> bool:
        return not (self.f_u.terms or self.f_v.terms or self.f_r.terms)

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self._evaluate(t)  # type: ignore[attr-defined]


def _compile(d: BodyDisturbance) -> Callable[[float], tuple[float, float, float]]:
    """f_E(t) as one generated expression (the integrator calls it 3x per step).

    Same arithmetic, term order and values as AxisSignal.__call__ (tested).
    """
    parts = []
    for axis in (d.f_u, d.f_v, d.f_r):
        expr = repr(axis.bias)
        for term in axis.terms:
            fn = "_sin" if term.function == "sin" else "_cos"
            expr = f"({expr} + {term.amplitude!r} * {fn}({term.omega!r} * t + {term.phase!r}))"
        parts.append(expr)
    if not (d.f_u.terms or d.f_v.terms or d.f_r.terms):
        constant = (d.f_u.bias, d.f_v.bias, d.f_r.bias)
        return lambda t: constant
    code = f"lambda t: ({parts[0]}, {parts[1]}, {parts[2]})"
    return eval(code, {"_sin": math.sin, "_cos": math.cos})  # built from validated floats only


NO_DISTURBANCE = BodyDisturbance("none", AxisSignal(0.0), AxisSignal(0.0), AxisSignal(0.0))


def _axis(values: Mapping[str, Any] | None) -> AxisSignal:
    """An AxisSignal from a SINUSOID_AXIS-validated mapping (None: zero)."""
    if values is None:
        return AxisSignal(0.0)
    terms = tuple(SinusoidTerm(t["amplitude"], t["omega"], t["phase"], t["function"]) for t in values["terms"])
    return AxisSignal(values["bias"], terms)


def disturbance_from_config(cfg: Mapping[str, Any] | None, where: str = "disturbance") -> BodyDisturbance:
    """Build a body-frame disturbance from its configuration block."""
    if cfg is None:
        return NO_DISTURBANCE
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with a type")
    kind = _TYPE.validate(cfg.get("type"), f"{where}.type")
    if kind == "none":
        if len(cfg) > 1:
            extra = sorted(str(k) for k in cfg if k != "type")[0]
            raise ValueError(f"{where}.{extra}: unknown key; expected one of type")
        return NO_DISTURBANCE
    if kind == "constant":
        values = DISTURBANCE_CONSTANT.validate(cfg, where)
        return BodyDisturbance(kind, *(AxisSignal(values[a]) for a in AXES))
    values = DISTURBANCE_SINUSOIDS.validate(cfg, where)
    return BodyDisturbance(kind, *(_axis(values[a]) for a in AXES))
