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
from ..validation import check_keys, require_choice, require_number

AXES = ("f_u", "f_v", "f_r")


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


def _axis_from_config(value: Any, where: str) -> AxisSignal:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a mapping with bias and terms")
    check_keys(value, optional=("bias", "terms"), where=where)
    bias = require_number(value.get("bias", 0.0), f"{where}.bias")
    raw_terms = value.get("terms", [])
    if not isinstance(raw_terms, list):
        raise ValueError(f"{where}.terms: expected a list of sinusoid terms")
    terms = []
    for i, term in enumerate(raw_terms):
        w = f"{where}.terms[{i}]"
        if not isinstance(term, Mapping):
            raise ValueError(f"{w}: expected a mapping with amplitude, omega, phase, function")
        check_keys(term, required=("amplitude", "omega"), optional=("phase", "function"), where=w)
        terms.append(
            SinusoidTerm(
                amplitude=require_number(term["amplitude"], f"{w}.amplitude"),
                omega=require_number(term["omega"], f"{w}.omega", minimum=0.0),
                phase=require_number(term.get("phase", 0.0), f"{w}.phase"),
                function=require_choice(term.get("function", "sin"), f"{w}.function", ("sin", "cos")),
            )
        )
    return AxisSignal(bias, tuple(terms))


def disturbance_from_config(cfg: Mapping[str, Any] | None, where: str = "disturbance") -> BodyDisturbance:
    """Build a body-frame disturbance from its configuration block."""
    if cfg is None:
        return NO_DISTURBANCE
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with a type")
    kind = require_choice(cfg.get("type"), f"{where}.type", ("none", "constant", "sinusoids"))
    if kind == "none":
        check_keys(cfg, required=("type",), where=where)
        return NO_DISTURBANCE
    check_keys(cfg, required=("type",), optional=AXES, where=where)
    if kind == "constant":
        axes = [AxisSignal(require_number(cfg.get(a, 0.0), f"{where}.{a}")) for a in AXES]
    else:
        axes = [_axis_from_config(cfg.get(a, {"bias": 0.0}), f"{where}.{a}") for a in AXES]
    return BodyDisturbance(kind, *axes)
