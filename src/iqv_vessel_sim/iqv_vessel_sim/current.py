"""The ocean current: constant and irrotational in the earth (NED) frame.

Configuration (the ``current`` block of a scenario, both optional, m/s):

    current: {V_x: 0.2, V_y: -0.1}

Its body-frame components R(psi)^T [V_x, V_y] are computed here only: the plant's
kinetics act on the velocity relative to the water, the controllers may be given
that velocity, and the metrics' K_m uses it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .scalar import scalar
from .schema import Block, Field

#: The ``current`` block of a scenario.
CURRENT = Block(
    "current",
    (
        Field("V_x", 0.0, "m/s", "Current velocity towards north (NED x), constant and irrotational."),
        Field("V_y", 0.0, "m/s", "Current velocity towards east (NED y)."),
    ),
)


@dataclass(frozen=True)
class OceanCurrent:
    """Constant, irrotational current in the earth (NED) frame (m/s)."""

    V_x: float = 0.0
    V_y: float = 0.0
    is_zero: bool = field(init=False, repr=False, compare=False)  # V_x == V_y == 0, set once

    def __post_init__(self) -> None:
        object.__setattr__(self, "is_zero", self.V_x == 0.0 and self.V_y == 0.0)

    def in_body(self, psi: float) -> tuple[float, float]:
        """R(psi)^T [V_x, V_y]: the current's (surge, sway) components (m/s)."""
        return self.in_body_cs(math.cos(psi), math.sin(psi))

    def in_body_cs(self, c: Any, s: Any) -> tuple[Any, Any]:
        """R(psi)^T [V_x, V_y] from c = cos(psi), s = sin(psi): floats or numpy arrays alike (m/s)."""
        return current_in_body(c, s, self.V_x, self.V_y)


@scalar
def current_in_body(c: Any, s: Any, V_x: float, V_y: float) -> tuple[Any, Any]:
    """R(psi)^T [V_x, V_y] (m/s) from c = cos(psi), s = sin(psi)."""
    return c * V_x + s * V_y, -s * V_x + c * V_y


@scalar
def water_relative_velocity(c: Any, s: Any, u: Any, v: Any, V_x: float, V_y: float) -> tuple[Any, Any]:
    """(u_r, v_r) = (u, v) - R(psi)^T [V_x, V_y]: the velocity relative to the water (m/s), from
    c = cos(psi), s = sin(psi); floats or numpy arrays alike. Without a current it is (u, v)."""
    vc_u, vc_v = current_in_body(c, s, V_x, V_y)
    return u - vc_u, v - vc_v


def current_from_config(cfg: Mapping[str, Any] | None, where: str = "current") -> OceanCurrent:
    if cfg is None:
        return OceanCurrent()
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with V_x, V_y (m/s)")
    values = CURRENT.validate(cfg, where)
    return OceanCurrent(values["V_x"], values["V_y"])
