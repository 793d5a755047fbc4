"""3-DOF horizontal-plane vessel model of the paper, eqs. (1)-(3).

Conventions: NED earth frame, body FRD frame, eta = [x, y, psi] (m, m, rad),
nu = [u, v, r] (m/s, m/s, rad/s), tau = [tau_u, 0, tau_r] (N, N m).
This module is the single home of M, C(nu), D(nu) and the kinetic energy;
the simulator, the controllers and the metrics all use it.

The per-sample coefficients are ``@scalar`` functions (iqv_vessel_sim.scalar) over
``VesselParams.packed``, the inertia and damping parameters as one float tuple in
the order ``PACKED_KEYS``: the Python callers and the compiled batch kernel run the
same source. The ``VesselParams`` forms below only unpack and call them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import parse_yaml_mapping, read_text_file, require_number

#: A float, or a float64 array that the same formula evaluates elementwise (one type per call).
FloatOrArray = TypeVar("FloatOrArray", float, NDArray[np.float64])

INERTIA_KEYS = ("m11", "m22", "m23", "m33")
DAMPING_KEYS = (
    "X_u",
    "X_abs_u_u",
    "Y_v",
    "Y_abs_v_v",
    "Y_abs_r_v",
    "Y_r",
    "Y_abs_v_r",
    "Y_abs_r_r",
    "N_v",
    "N_abs_v_v",
    "N_abs_r_v",
    "N_r",
    "N_abs_v_r",
    "N_abs_r_r",
)
#: vessel.damping_model: "linear" zeroes every quadratic and cross-drag term.
DAMPING_MODELS = ("full", "linear")
#: Order of ``VesselParams.packed`` (indices 0-3 inertia, 4-17 damping).
PACKED_KEYS = INERTIA_KEYS + DAMPING_KEYS


class HullValues(NamedTuple):
    """The inertia (kg, kg m, kg m^2) and damping parameters of eq. (3) as one record of floats, in the order
    PACKED_KEYS: what the shared ``@scalar`` equations take (``VesselParams.packed``), and what the batch
    kernel's compiled loop rebuilds from its packed rows (a NamedTuple numba compiles)."""

    m11: float
    m22: float
    m23: float
    m33: float
    X_u: float
    X_abs_u_u: float
    Y_v: float
    Y_abs_v_v: float
    Y_abs_r_v: float
    Y_r: float
    Y_abs_v_r: float
    Y_abs_r_r: float
    N_v: float
    N_abs_v_v: float
    N_abs_r_v: float
    N_r: float
    N_abs_v_r: float
    N_abs_r_r: float


assert HullValues._fields == PACKED_KEYS, "HullValues must list PACKED_KEYS in order"
#: |x|, |y| (m), |psi| (rad), |u|, |v| (m/s), |r| (rad/s) or a controller state beyond this, or any
#: non-finite value, is a diverged run: the engine, the batch kernel, the simulator and iqv-metrics stop there.
DIVERGENCE_LIMIT = 1e6
LIMIT_KEYS = ("tau_u_max", "tau_r_max", "u_max", "v_max")
#: thrusters[i].axis: a fixed axis instead of an angle (surge: +x forward; sway: +y starboard).
THRUSTER_AXES = {"surge": 0.0, "sway": 0.5 * math.pi}

#: SI unit of each inertia and damping parameter of eq. (3) (the damping terms multiply |u|, |v|, |r|).
PARAMETER_UNITS = {
    "m11": "kg",
    "m22": "kg",
    "m23": "kg m",
    "m33": "kg m^2",
    "X_u": "kg/s",
    "X_abs_u_u": "kg/m",
    "Y_v": "kg/s",
    "Y_abs_v_v": "kg/m",
    "Y_abs_r_v": "kg",
    "Y_r": "kg m/s",
    "Y_abs_v_r": "kg",
    "Y_abs_r_r": "kg m",
    "N_v": "kg m/s",
    "N_abs_v_v": "kg",
    "N_abs_r_v": "kg m",
    "N_r": "kg m^2/s",
    "N_abs_v_r": "kg m",
    "N_abs_r_r": "kg m^2",
}


def _inertia(key: str) -> Field:
    if key == "m23":
        return Field(key, None, "kg m", "Sway-yaw inertia coupling of M; m22 m33 - m23^2 > 0.", required=True)
    meaning = {"m11": "surge mass (m - X_udot)", "m22": "sway mass (m - Y_vdot)", "m33": "yaw inertia (J_z - N_rdot)"}
    return Field(
        key,
        None,
        PARAMETER_UNITS[key],
        f"M, eq. (3): {meaning[key]}.",
        minimum=0.0,
        exclusive_minimum=True,
        required=True,
    )


def _damping(key: str) -> Field:
    term = re.sub(r"_abs_([uvr])_([uvr])", r"_|\1|\2", key)  # X_abs_u_u is X_|u|u
    return Field(key, None, PARAMETER_UNITS[key], f"D(nu), eq. (3): {term}.", minimum=0.0, required=True)


VESSEL_LIMITS = Block(
    "limits",
    (
        Field(
            "tau_u_max",
            None,
            "N",
            "Largest surge force |tau_u| the thrusters give.",
            minimum=0.0,
            exclusive_minimum=True,
            required=True,
        ),
        Field(
            "tau_r_max",
            None,
            "N m",
            "Largest yaw moment |tau_r| the thrusters give.",
            minimum=0.0,
            exclusive_minimum=True,
            required=True,
        ),
        Field(
            "u_max",
            None,
            "m/s",
            "Surge speed limit |u|: the limit report and plots, and the controller node's odometry plausibility bound.",
            minimum=0.0,
            exclusive_minimum=True,
            required=True,
        ),
        Field(
            "v_max",
            None,
            "m/s",
            "Sway speed limit |v| (used as u_max).",
            minimum=0.0,
            exclusive_minimum=True,
            required=True,
        ),
    ),
)
THRUSTER = Block(
    "thrusters[i]",
    (
        Field(
            "name",
            None,
            "",
            "A letter, then letters, digits or '_'; unique in the layout; the allocator's topic thrusters/<name>/cmd.",
            kind="string",
            required=True,
        ),
        Field("x", None, "m", "Where the thrust acts: forward of the body origin (FRD).", required=True),
        Field("y", None, "m", "Where the thrust acts: to starboard of the body origin (FRD).", required=True),
        Field(
            "angle",
            None,
            "rad",
            "Direction of positive thrust, from +x towards +y (FRD, 0 = forward); give exactly one of angle and axis.",
            minimum=-2.0 * math.pi,
            maximum=2.0 * math.pi,
        ),
        Field(
            "axis",
            None,
            "",
            "Instead of an angle: surge (angle 0, a fixed propeller) or sway (angle pi/2, a tunnel thruster pushing "
            "to starboard).",
            kind="choice",
            choices=tuple(THRUSTER_AXES),
        ),
        Field(
            "max_forward",
            None,
            "N",
            "Largest force along the direction; max_forward + max_reverse > 0.",
            minimum=0.0,
            required=True,
        ),
        Field(
            "max_reverse", None, "N", "Largest force against the direction (a magnitude).", minimum=0.0, required=True
        ),
        Field(
            "time_constant", 0.0, "s", "First-order lag of the delivered thrust (0: none).", minimum=0.0, maximum=60.0
        ),
    ),
)
#: A vessel file (config/vessels/*.yaml).
VESSEL_FILE = Block(
    "vessel file",
    (
        Field("name", None, "", "The vessel's name (non-empty).", kind="string", required=True),
        *(_inertia(k) for k in INERTIA_KEYS),
        *(_damping(k) for k in DAMPING_KEYS),
        Field(
            "limits",
            None,
            "",
            "Actuator and velocity limits (Section 5.1.1 / 5.1.2).",
            kind="block",
            block=VESSEL_LIMITS,
            required=True,
        ),
        Field(
            "thrusters",
            None,
            "",
            "Optional thruster layout (docs/real-vessel.md); without it only the limits box describes the actuators.",
            kind="list",
            block=THRUSTER,
            min_items=1,
        ),
    ),
)


#: The inertia and damping fields of a vessel file, by key (VesselParams.with_factors checks products by them).
_PACKED_FIELDS = {k: VESSEL_FILE[k] for k in PACKED_KEYS}
assert all(f.kind == "number" and f.maximum is None and f.minimum in (None, 0.0) for f in _PACKED_FIELDS.values()), (
    "with_factors relies on every inertia and damping bound being a minimum of 0, which a factor > 0 keeps"
)


def _file_name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(
            f"{where}: expected a vessel file name (a string), got {type(value).__name__}"
            f"{'' if value is None else ' ' + repr(value)[:60]}"
        )
    return value


def _overrides(value: Any, where: str) -> dict[str, Any]:
    """vessel.overrides: a mapping (its keys and values are checked as the vessel file's fields)."""
    if value is None or value == {}:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a mapping of parameter: value")
    return dict(value)


def _plant_scale(value: Any, where: str) -> dict[str, float]:
    """vessel.plant_scale: {inertia or damping parameter: factor > 0}."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a mapping of parameter: factor (> 0)")
    out: dict[str, float] = {}
    for key, factor in value.items():
        if key not in PACKED_KEYS:
            raise ValueError(f"{where}.{key}: unknown vessel parameter; expected one of {', '.join(PACKED_KEYS)}")
        out[key] = require_number(factor, f"{where}.{key}", minimum=0.0, exclusive=True)
    return out


#: The ``vessel`` block of a scenario (``vessel: NAME`` is short for ``vessel: {file: NAME}``); vessel_file and
#: damping_model of the simulator and controller nodes are its file and damping_model.
VESSEL = Block(
    "vessel",
    (
        Field(
            "file",
            "kambara.yaml",
            "path",
            "Vessel parameter file (YAML, see config/vessels): an absolute path, a path relative to the "
            "scenario file (for a node's vessel_file: to the working directory), or a file name in the "
            "installed config/vessels.",
            kind="custom",
            check=_file_name,
            allowed="file name",
            required=True,
        ),
        Field(
            "overrides",
            None,
            "SI",
            "Per-parameter overrides of the vessel file, e.g. {m23: -500.0, tau_u_max: 300.0}: any inertia, "
            "damping or limit key, checked as in the file.",
            kind="custom",
            check=_overrides,
            allowed="mapping",
        ),
        Field(
            "damping_model",
            "full",
            "",
            "Damping terms used: full (the vessel file) or linear (every quadratic and cross-drag term zeroed).",
            kind="choice",
            choices=DAMPING_MODELS,
        ),
        Field(
            "plant_scale",
            None,
            "1",
            "Factors (> 0) of inertia or damping parameters of the simulated plant only, e.g. {m11: 1.2}; the "
            "controller's nominal model stays (1 - W) x the file with its overrides.",
            kind="custom",
            check=_plant_scale,
            allowed="mapping of factors > 0",
        ),
    ),
)


@dataclass(frozen=True)
class VesselLimits:
    """Actuator and velocity limits (Section 5.1.1 / 5.1.2)."""

    tau_u_max: float  # N
    tau_r_max: float  # N m
    u_max: float  # m/s
    v_max: float  # m/s


@dataclass(frozen=True)
class Thruster:
    """One thruster of the layout, body FRD frame.

    Thrust ``f`` (N) acts along (cos angle, sin angle) at (x, y); ``f`` lies in
    [-max_reverse, max_forward]. ``time_constant`` is the first-order lag of
    the delivered thrust (s, 0 for none).
    """

    name: str
    x: float  # m, forward of the body origin
    y: float  # m, to starboard
    angle: float  # rad, thrust direction from +x towards +y (FRD)
    max_forward: float  # N
    max_reverse: float  # N (magnitude)
    time_constant: float = 0.0  # s

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "x": self.x,
            "y": self.y,
            "angle": self.angle,
            "max_forward": self.max_forward,
            "max_reverse": self.max_reverse,
            "time_constant": self.time_constant,
        }


@dataclass(frozen=True)
class VesselParams:
    """Rigid-body + added-mass inertia and damping coefficients, eq. (3).

    Damping coefficients are non-negative and multiply absolute velocities
    (``X_abs_u_u`` is X_|u|u, ``Y_abs_r_v`` is Y_|r|v, ...).
    """

    name: str
    m11: float  # kg
    m22: float  # kg
    m23: float  # kg m
    m33: float  # kg m^2
    X_u: float  # kg/s
    X_abs_u_u: float  # kg/m
    Y_v: float  # kg/s
    Y_abs_v_v: float  # kg/m
    Y_abs_r_v: float  # kg
    Y_r: float  # kg m/s
    Y_abs_v_r: float  # kg
    Y_abs_r_r: float  # kg m
    N_v: float  # kg m/s
    N_abs_v_v: float  # kg
    N_abs_r_v: float  # kg m
    N_r: float  # kg m^2/s
    N_abs_v_r: float  # kg m
    N_abs_r_r: float  # kg m^2
    limits: VesselLimits
    #: optional thruster layout (empty: only the symmetric limits box describes the actuators)
    thrusters: tuple[Thruster, ...] = ()

    @cached_property
    def packed(self) -> HullValues:
        """The inertia and damping parameters as one record of floats, in the order PACKED_KEYS."""
        return HullValues(*(float(getattr(self, k)) for k in PACKED_KEYS))

    # --- derived quantities (eq. 6) ---
    @cached_property
    def delta(self) -> float:
        """det of the sway-yaw inertia block, m22 m33 - m23^2 (kg^2 m^2)."""
        return self.m22 * self.m33 - self.m23 * self.m23

    @cached_property
    def Y23(self) -> float:
        """Y_23 = -m23/m22 (m), eq. (6)."""
        return -self.m23 / self.m22

    @property
    def N1(self) -> float:
        return self.m11

    @property
    def N2(self) -> float:
        return self.m22

    @cached_property
    def N3(self) -> float:
        """N3 = m33 - m23^2/m22 (kg m^2), eq. (6)."""
        return n3_of(self.packed)

    def scaled(self, factor: float) -> VesselParams:
        """Every inertia and damping parameter times ``factor`` (limits kept)."""
        values = {k: getattr(self, k) * factor for k in INERTIA_KEYS + DAMPING_KEYS}
        return replace(self, **values)

    def without_nonlinear_damping(self) -> VesselParams:
        """Linear damping only (X_u, Y_v, Y_r, N_v, N_r kept, the rest zero)."""
        values: dict[str, Any] = {k: 0.0 for k in DAMPING_KEYS if "abs" in k}
        return replace(self, **values)

    def with_factors(self, factors: Mapping[str, float], where: str) -> VesselParams:
        """A copy with some inertia and damping parameters multiplied by factors (limits kept), for factors
        that VESSEL's plant_scale validated (known parameters, finite, > 0) on a validated vessel.

        A positive factor keeps every bound of those fields (each is a minimum of 0, open or closed: checked
        below), so only what the product itself can break is checked: overflow to inf and a positive value
        rounded to 0 (the field's own check then names ``where.KEY``), and M positive definite, which
        factors on m22, m33, m23 can break. The rest of the vessel is not validated again."""
        values: dict[str, Any] = {}
        for key, factor in factors.items():
            if key not in _PACKED_FIELDS:
                raise ValueError(f"{where}.{key}: unknown vessel parameter; expected one of {', '.join(PACKED_KEYS)}")
            x = getattr(self, key) * factor
            if not (x != 0.0 and math.isfinite(x)):  # the rare case: the field's rule decides (0 is valid damping)
                x = _PACKED_FIELDS[key].validate(x, f"{where}.{key}")
            values[key] = x
        if "m22" in values or "m33" in values or "m23" in values:
            m = values.get
            _require_positive_definite(m("m22", self.m22), m("m33", self.m33), m("m23", self.m23), where)
        return replace(self, **values)

    def with_overrides(self, overrides: Mapping[str, Any], where: str = "overrides") -> VesselParams:
        """A copy with some parameters replaced; validated like a file."""
        data = self.to_dict()
        for key, value in overrides.items():
            if key in LIMIT_KEYS:
                data["limits"][key] = value
            elif key in INERTIA_KEYS or key in DAMPING_KEYS or key == "name":
                data[key] = value
            else:
                raise ValueError(
                    f"{where}.{key}: unknown vessel parameter; expected one of "
                    f"{', '.join(INERTIA_KEYS + DAMPING_KEYS + LIMIT_KEYS)}"
                )
        return vessel_from_dict(data, where=where)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        for k in INERTIA_KEYS + DAMPING_KEYS:
            out[k] = getattr(self, k)
        out["limits"] = {k: getattr(self.limits, k) for k in LIMIT_KEYS}
        if self.thrusters:
            out["thrusters"] = [t.to_dict() for t in self.thrusters]
        return out


def thruster_from_dict(data: Any, where: str) -> Thruster:
    """One thrusters[i] entry, validated; errors name the field (``where.field``)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected a mapping with {', '.join(THRUSTER.required)} and angle or axis")
    return _thruster(THRUSTER.validate(data, where), where)


def _thruster(d: Mapping[str, Any], where: str) -> Thruster:
    """A Thruster from a THRUSTER-validated mapping, with the rules between its fields."""
    name = d["name"]
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise ValueError(
            f"{where}.name: expected a letter then letters, digits or '_' (it becomes a topic name), got {name!r}"
        )
    if (d["angle"] is None) == (d["axis"] is None):
        raise ValueError(
            f"{where}.angle: give exactly one of angle (rad, FRD, 0 = forward) or axis ({' | '.join(THRUSTER_AXES)})"
        )
    if d["max_forward"] + d["max_reverse"] <= 0.0:
        raise ValueError(
            f"{where}.max_forward: max_forward + max_reverse must be > 0 N (a thruster that can give no force)"
        )
    return Thruster(
        name=name,
        x=d["x"],
        y=d["y"],
        angle=THRUSTER_AXES[d["axis"]] if d["angle"] is None else d["angle"],
        max_forward=d["max_forward"],
        max_reverse=d["max_reverse"],
        time_constant=d["time_constant"],
    )


def thrusters_from_list(data: Any, where: str) -> tuple[Thruster, ...]:
    """The vessel file's ``thrusters`` list (at least one entry, unique names)."""
    entries = VESSEL_FILE["thrusters"].validate(data, where)
    return _unique(tuple(_thruster(d, f"{where}[{i}]") for i, d in enumerate(entries)), where)


def _unique(out: tuple[Thruster, ...], where: str) -> tuple[Thruster, ...]:
    seen: set[str] = set()
    for i, t in enumerate(out):
        if t.name in seen:
            raise ValueError(f"{where}[{i}].name: duplicate thruster name {t.name!r}")
        seen.add(t.name)
    return out


def _require_positive_definite(m22: float, m33: float, m23: float, where: str) -> None:
    """M of eq. (3) positive definite: m22 m33 - m23^2 > 0 (m11 > 0 is its field's minimum)."""
    delta = m22 * m33 - m23**2
    if not delta > 0.0:
        raise ValueError(
            f"{where}.m23: M must be positive definite, need m22*m33 - m23^2 > 0 "
            f"(got {m22}*{m33} - ({m23})^2 = {delta})"
        )


def vessel_from_dict(data: Mapping[str, Any], where: str = "vessel") -> VesselParams:
    """Build and validate vessel parameters from a flat mapping (the fields of ``VESSEL_FILE``).

    Accepted layout: ``name``, the inertia keys, the damping keys and a
    ``limits`` mapping (all keys required, no unknown keys), and an optional
    ``thrusters`` list (see ``thruster_from_dict``).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
    v = VESSEL_FILE.validate(data, where)
    name = v["name"]
    if not name:
        raise ValueError(f"{where}.name: expected a non-empty string")
    values = {k: v[k] for k in PACKED_KEYS}
    limits = VesselLimits(**v["limits"])
    _require_positive_definite(values["m22"], values["m33"], values["m23"], where)
    entries = v["thrusters"]
    thrusters: tuple[Thruster, ...] = ()
    if entries is not None:
        w = f"{where}.thrusters"
        thrusters = _unique(tuple(_thruster(d, f"{w}[{i}]") for i, d in enumerate(entries)), w)
    return VesselParams(name=name, limits=limits, thrusters=thrusters, **values)


#: Parsed vessel files by (resolved path, text): a campaign expands thousands of scenarios on one
#: vessel file, and parsing its YAML costs ~2 ms, reading it ~20 us. VesselParams is frozen.
_VESSEL_FILES: dict[tuple[str, str], VesselParams] = {}
_VESSEL_FILES_MAX = 64


def load_vessel(path: str | Path, overrides: Mapping[str, Any] | None = None) -> VesselParams:
    """Load a vessel YAML file (see config/vessels) and apply optional overrides.

    The file is read on every call; text seen before (at the same path) is not parsed again."""
    p = Path(path)
    text = read_text_file(p)
    key = (str(p.resolve()), text)
    params = _VESSEL_FILES.get(key)
    if params is None:
        params = vessel_from_dict(parse_yaml_mapping(text, str(p)), where=str(p))
        if len(_VESSEL_FILES) >= _VESSEL_FILES_MAX:
            _VESSEL_FILES.pop(next(iter(_VESSEL_FILES)))  # the oldest entry
        _VESSEL_FILES[key] = params
    if overrides:
        params = params.with_overrides(overrides, where=f"{path} overrides")
    return params


# ---------------------------------------------------------------------------
# Coefficients of eq. (3). Scalars, so the integrator's hot loop can use them.
# ---------------------------------------------------------------------------
@scalar
def damping_of(P: HullValues, u: float, v: float, r: float) -> tuple[float, float, float, float, float]:
    """(d11, d22, d23, d32, d33) of D(nu), eq. (3) with absolute velocities; P = VesselParams.packed."""
    au, av, ar = abs(u), abs(v), abs(r)
    d11 = P.X_u + P.X_abs_u_u * au
    d22 = P.Y_v + P.Y_abs_v_v * av + P.Y_abs_r_v * ar
    d23 = P.Y_r + P.Y_abs_v_r * av + P.Y_abs_r_r * ar
    d32 = P.N_v + P.N_abs_v_v * av + P.N_abs_r_v * ar
    d33 = P.N_r + P.N_abs_v_r * av + P.N_abs_r_r * ar
    return d11, d22, d23, d32, d33


@scalar
def n3_of(P: HullValues) -> float:
    """N3 = m33 - m23^2/m22 (kg m^2), eq. (6): the yaw quasi-inertia."""
    return P.m33 - P.m23 * P.m23 / P.m22


@scalar
def coriolis_of(P: HullValues, u: float, v: float, r: float) -> tuple[float, float]:
    """(c13, c23) of C(nu), eq. (3): c13 = -m22 v - m23 r, c23 = m11 u."""
    return -P.m22 * v - P.m23 * r, P.m11 * u


@scalar
def drift_forces_of(P: HullValues, u: float, v: float, r: float) -> tuple[float, float, float]:
    """n = C(nu) nu + D(nu) nu (N, N, N m)."""
    c13, c23 = coriolis_of(P, u, v, r)
    d11, d22, d23, d32, d33 = damping_of(P, u, v, r)
    n1 = c13 * r + d11 * u
    n2 = c23 * r + d22 * v + d23 * r
    n3 = -c13 * u - c23 * v + d32 * v + d33 * r
    return n1, n2, n3


@scalar
def body_acceleration_of(
    P: HullValues, u: float, v: float, r: float, f1: float, f2: float, f3: float
) -> tuple[float, float, float]:
    """nu_dot solving M nu_dot = f - C(nu) nu - D(nu) nu, eq. (2); f = tau + f_E (body frame)."""
    n1, n2, n3 = drift_forces_of(P, u, v, r)
    b2, b3 = f2 - n2, f3 - n3
    delta = P.m22 * P.m33 - P.m23 * P.m23
    return (
        (f1 - n1) / P.m11,
        (P.m33 * b2 - P.m23 * b3) / delta,
        (P.m22 * b3 - P.m23 * b2) / delta,
    )


@scalar
def kinetic_energy_of(P: HullValues, u: FloatOrArray, v: FloatOrArray, r: FloatOrArray) -> FloatOrArray:
    """KE = 1/2 nu^T M nu (J); floats or numpy arrays alike."""
    return 0.5 * (P.m11 * u * u + P.m22 * v * v + 2.0 * P.m23 * v * r + P.m33 * r * r)


@scalar
def clamp_wrench(tau_u: float, tau_r: float, tau_u_max: float, tau_r_max: float) -> tuple[float, float]:
    """The thrust box: tau_u in [-tau_u_max, tau_u_max] (N), tau_r in [-tau_r_max, tau_r_max] (N m)."""
    return min(max(tau_u, -tau_u_max), tau_u_max), min(max(tau_r, -tau_r_max), tau_r_max)


def damping_coefficients(p: VesselParams, u: float, v: float, r: float) -> tuple[float, float, float, float, float]:
    """(d11, d22, d23, d32, d33) of D(nu), eq. (3) with absolute velocities."""
    return damping_of(p.packed, u, v, r)


def coriolis_coefficients(p: VesselParams, u: float, v: float, r: float) -> tuple[float, float]:
    """(c13, c23) of C(nu), eq. (3): c13 = -m22 v - m23 r, c23 = m11 u."""
    return coriolis_of(p.packed, u, v, r)


def drift_forces(p: VesselParams, u: float, v: float, r: float) -> tuple[float, float, float]:
    """n = C(nu) nu + D(nu) nu (N, N, N m)."""
    return drift_forces_of(p.packed, u, v, r)


def body_acceleration(
    p: VesselParams, u: float, v: float, r: float, f1: float, f2: float, f3: float
) -> tuple[float, float, float]:
    """nu_dot solving M nu_dot = f - C(nu) nu - D(nu) nu, eq. (2).

    ``f`` is the total generalised force (tau + f_E) in the body frame.
    """
    return body_acceleration_of(p.packed, u, v, r, f1, f2, f3)


def rotation(psi: float) -> NDArray[np.float64]:
    """R(psi), eq. (3)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mass_matrix(p: VesselParams) -> NDArray[np.float64]:
    """M, eq. (3)."""
    return np.array([[p.m11, 0.0, 0.0], [0.0, p.m22, p.m23], [0.0, p.m23, p.m33]])


def coriolis_matrix(p: VesselParams, nu: NDArray[np.float64]) -> NDArray[np.float64]:
    """C(nu), eq. (3) (skew-symmetric)."""
    c13, c23 = coriolis_coefficients(p, float(nu[0]), float(nu[1]), float(nu[2]))
    return np.array([[0.0, 0.0, c13], [0.0, 0.0, c23], [-c13, -c23, 0.0]])


def damping_matrix(p: VesselParams, nu: NDArray[np.float64]) -> NDArray[np.float64]:
    """D(nu), eq. (3)."""
    d11, d22, d23, d32, d33 = damping_coefficients(p, float(nu[0]), float(nu[1]), float(nu[2]))
    return np.array([[d11, 0.0, 0.0], [0.0, d22, d23], [0.0, d32, d33]])


def kinetic_energy(p: VesselParams, u: FloatOrArray, v: FloatOrArray, r: FloatOrArray) -> FloatOrArray:
    """KE = 1/2 nu^T M nu (J); floats or numpy arrays alike."""
    return kinetic_energy_of(p.packed, u, v, r)


def vessel_field_names() -> tuple[str, ...]:
    return tuple(f.name for f in fields(VesselParams))
