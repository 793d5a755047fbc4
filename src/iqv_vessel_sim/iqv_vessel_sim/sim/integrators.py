"""Fixed-step explicit Runge-Kutta integrators on plain float sequences.

``rk3`` is Bogacki-Shampine (MATLAB/Simulink ode3): c = (0, 1/2, 3/4),
b = (2/9, 1/3, 4/9). ``rk4`` is the classical fourth-order method; ``euler``
is there for convergence tests.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from iqv_vessel_sim.scalar import scalar

Derivative = Callable[..., Sequence[float]]  # f(t, y, *args)
Integrator = Callable[..., list[float]]  # step(f, t, y, h, *args)


#: Bogacki-Shampine nodes c2, c3 (the weights are in bs3_update).
BS3_C2 = 0.5
BS3_C3 = 0.75


def euler_step(f: Derivative, t: float, y: Sequence[float], h: float, *args: Any) -> list[float]:
    k1 = f(t, y, *args)
    return [yi + h * a for yi, a in zip(y, k1, strict=True)]


def rk3_step(f: Derivative, t: float, y: Sequence[float], h: float, *args: Any) -> list[float]:
    """One Bogacki-Shampine step (third order); ``args`` are passed on to f."""
    k1 = f(t, y, *args)
    h2, h3 = BS3_C2 * h, BS3_C3 * h
    k2 = f(t + h2, [yi + h2 * a for yi, a in zip(y, k1, strict=True)], *args)
    k3 = f(t + h3, [yi + h3 * b for yi, b in zip(y, k2, strict=True)], *args)
    return [bs3_update(yi, h, a, b, c) for yi, a, b, c in zip(y, k1, k2, k3, strict=True)]


@scalar
def bs3_update(y: float, h: float, k1: float, k2: float, k3: float) -> float:
    """y + h (2/9 k1 + 1/3 k2 + 4/9 k3): the Bogacki-Shampine update of one component."""
    return y + h * (2.0 / 9.0 * k1 + 1.0 / 3.0 * k2 + 4.0 / 9.0 * k3)


def rk4_step(f: Derivative, t: float, y: Sequence[float], h: float, *args: Any) -> list[float]:
    """One classical Runge-Kutta step (fourth order); ``args`` are passed on to f."""
    k1 = f(t, y, *args)
    k2 = f(t + 0.5 * h, [yi + 0.5 * h * a for yi, a in zip(y, k1, strict=True)], *args)
    k3 = f(t + 0.5 * h, [yi + 0.5 * h * b for yi, b in zip(y, k2, strict=True)], *args)
    k4 = f(t + h, [yi + h * c for yi, c in zip(y, k3, strict=True)], *args)
    return [yi + h / 6.0 * (a + 2.0 * b + 2.0 * c + d) for yi, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True)]


INTEGRATORS: dict[str, Integrator] = {"euler": euler_step, "rk3": rk3_step, "rk4": rk4_step}


def get_integrator(name: str) -> Integrator:
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"integrator: expected one of {', '.join(INTEGRATORS)}, got {name!r}") from None
