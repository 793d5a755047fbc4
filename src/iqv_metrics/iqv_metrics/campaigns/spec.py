"""Campaign files: many runs of one base scenario over grid and random factors.

A campaign file (config/campaigns/*.yaml, schema in docs/campaigns.md):

    name: kambara_plant_20
    base: kambara_cycloid_var.yaml     # any scenario file (next to this file, or in config/scenarios)
    set: {duration: 200.0}             # --set-style overrides of the base (dotted keys)
    seed: 20261216                     # the random factors' root seed
    runs: 50                           # runs per grid cell
    paired: true                       # runs differing only in grid factors share every draw
    grid:                              # the cartesian product of these lists is the set of cells
      scenario: [sirene_cycloid_const.yaml, kambara_cycloid_var.yaml]   # the base itself, per cell
      controller.W: [0.0, 0.2]
      controller: {iqv: {...}, cl: {...}}   # a mapping = labelled values (the label is the column)
    random:
      controller.gains.k_x: {dist: loguniform, low: 5, high: 50}
      plant_scale: {params: all, dist: uniform, low: -0.2, high: 0.2}
      start_pose: {box: {x: [-2, 2], y: [-2, 2], psi: [-0.3, 0.3]}}
      disturbance: {scale: {dist: uniform, low: 0, high: 3}, random_phases: true}
      current: {speed: {dist: uniform, low: 0, high: 0.2}, direction: {dist: uniform, low: -3.1416, high: 3.1416}}

Run ``i`` is fully determined by (file, i): cell ``i // runs`` (grid in file
order, last factor fastest), replicate ``i % runs``; every random factor draws
from its own stream ``SeedSequence(seed, spawn_key=(replicate, [unpaired cell
indices...], factor position))``, so adding a factor does not move the others
and paired cells see the same draws. ``scenario_dict(i)`` is the scenario the
run executes; ``iqv-campaign expand FILE --index i`` prints it.
"""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np
import yaml

from iqv_metrics.scenario import Scenario, load_scenario_dict, scenario_from_dict, set_dotted
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import DAMPING_KEYS, INERTIA_KEYS, VESSEL, VesselParams
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import check_keys, copy_plain, load_yaml_mapping, require_number
from iqv_vessel_sim.vessel_setup import plant_scaled

#: The grid factor whose values are base scenario files (it replaces ``base``).
SCENARIO_FACTOR = "scenario"
DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "loguniform")
#: Random factors with a meaning of their own (every other name is a dotted scenario key).
SPECIAL_FACTORS = ("plant_scale", "start_pose", "disturbance", "current")
PLANT_PARAMETERS = INERTIA_KEYS + DAMPING_KEYS
#: Most runs in one campaign (grid cells x runs), checked when the file is loaded: about two hours of
#: the batch kernel at 7 ms a run on 2 cores, and the part files' 7-digit run numbers.
MAX_RUNS = 1_000_000
#: Most grid cells: every cell is validated as a scenario when the file is loaded (~0.3 ms each).
MAX_CELLS = 10_000
#: Cells whose scenario a process keeps (Campaign._cell): a chunk of runs lies in one or two cells.
CELLS_KEPT = 16
#: A truncated normal's interval must hold at least this probability: below it the inverse CDF cannot
#: place a draw inside the interval (doubles end near 1e-308).
MIN_TRUNCATED_MASS = 1e-300


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value or any(c in value for c in "/\\ "):
        raise ValueError(f"{where}: expected a non-empty name without spaces or slashes, got {value!r}")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where}: expected text, got {value!r}")
    return value


def _mapping_of(what: str) -> Callable[[Any, str], dict[str, Any]]:
    def check(value: Any, where: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected a mapping of {what}")
        return value

    return check


def _paired(value: Any, where: str) -> bool | list[Any]:
    if isinstance(value, bool) or (isinstance(value, list) and all(isinstance(k, str) for k in value)):
        return value
    raise ValueError(f"{where}: expected true, false or a list of grid factor keys")


#: A campaign file (config/campaigns/*.yaml); grid and random are read by load_campaign, the
#: distributions by the DISTRIBUTION_BLOCKS below.
CAMPAIGN = Block(
    "campaign",
    (
        Field(
            "name",
            None,
            "",
            "The campaign's name: the default output directory out/campaigns/NAME and the report's title.",
            kind="custom",
            check=_name,
            allowed="text without spaces or slashes",
            required=True,
        ),
        Field("description", None, "", "Free text, shown in the report.", kind="custom", check=_text, allowed="text"),
        Field(
            "base",
            None,
            "",
            "The base scenario file (next to this file, or in config/scenarios); or give a grid factor "
            "`scenario` (a list of scenario files) instead.",
            kind="custom",
            check=_text,
            allowed="scenario file name",
        ),
        Field(
            "set",
            None,
            "",
            "Overrides of the base scenario, as --set takes them (dotted.key: value).",
            kind="custom",
            check=_mapping_of("dotted.key: value"),
            allowed="mapping dotted.key: value",
        ),
        Field("seed", 0, "", "Root seed of every random factor's stream.", kind="integer", minimum=0),
        Field(
            "runs",
            1,
            "",
            f"Runs per grid cell (cells x runs at most {MAX_RUNS:,}).",
            kind="integer",
            minimum=1,
            maximum=MAX_RUNS,
        ),
        Field(
            "paired",
            False,
            "",
            "Runs that differ only in these grid factors share every random draw (true: all grid factors).",
            kind="custom",
            check=_paired,
            allowed="`true` \\| `false` \\| list of grid factor keys",
        ),
        Field(
            "grid",
            None,
            "",
            f"Factors whose cartesian product is the set of cells (at most {MAX_CELLS:,}): dotted.key: [values], "
            "or {label: value} for labelled values; `scenario`: base scenario files.",
            kind="custom",
            check=_mapping_of("dotted.key: [values] or {label: value}"),
            allowed="mapping dotted.key: list \\| mapping",
        ),
        Field(
            "random",
            None,
            "",
            "Factors drawn per run: dotted.key: distribution, or plant_scale, start_pose, disturbance, current "
            "(docs/campaigns.md).",
            kind="custom",
            check=_mapping_of("factor: distribution"),
            allowed="mapping factor: distribution",
        ),
    ),
)

_DIST = Field("dist", None, "", "The distribution.", kind="choice", choices=DISTRIBUTIONS, required=True)
_LOW = Field("low", None, "", "Lower end of the support (the factor's unit).", required=True)
_HIGH = Field("high", None, "", "Upper end of the support, > low.", required=True)
_MEAN = Field("mean", None, "", "Mean of the normal (the factor's unit).", required=True)
_STD = Field("std", None, "", "Standard deviation, > 0.", minimum=0.0, exclusive_minimum=True, required=True)
#: The keys of each distribution of a random factor: {dist: KIND, ...}.
DISTRIBUTION_BLOCKS = {
    "uniform": Block("uniform", (_DIST, _LOW, _HIGH), "Uniform on [low, high)."),
    "loguniform": Block(
        "loguniform",
        (
            _DIST,
            Field("low", None, "", "Lower end, > 0.", minimum=0.0, exclusive_minimum=True, required=True),
            _HIGH,
        ),
        "exp of a uniform on [ln low, ln high): for gains spanning decades.",
    ),
    "normal": Block("normal", (_DIST, _MEAN, _STD), "Normal."),
    "truncnormal": Block(
        "truncnormal",
        (_DIST, _MEAN, _STD, _LOW, _HIGH),
        "Normal truncated to [low, high] (drawn by the inverse CDF; refused when the interval holds almost "
        "no probability).",
    ),
}


@dataclass(frozen=True)
class Distribution:
    """A scalar distribution: uniform [low, high), normal, normal truncated to [low, high], log-uniform."""

    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.kind == "normal":
            return float(rng.normal(self.mean, self.std))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        # truncated normal by the inverse CDF (one uniform draw, no rejection loop)
        z_low, z_high, mirrored = self._lower_side()
        lo, hi = _phi(z_low), _phi(z_high)
        p = lo + (hi - lo) * float(rng.uniform())
        z = min(max(_STANDARD_NORMAL.inv_cdf(min(max(p, sys.float_info.min), 1.0 - 1e-16)), z_low), z_high)
        x = self.mean - self.std * z if mirrored else self.mean + self.std * z
        return float(min(max(x, self.low), self.high))

    def draws(self, rng: np.random.Generator, n: int) -> list[float]:
        """``n`` successive draws, the numbers ``n`` calls of ``draw`` give: numpy's uniform and normal
        of size n take the same stream in the same order (one call instead of n: ~2 us each)."""
        if self.kind == "uniform":
            return list(rng.uniform(self.low, self.high, size=n).tolist())
        if self.kind == "normal":
            return list(rng.normal(self.mean, self.std, size=n).tolist())
        if self.kind == "loguniform":
            return [math.exp(x) for x in rng.uniform(math.log(self.low), math.log(self.high), size=n).tolist()]
        return [self.draw(rng) for _ in range(n)]

    def _lower_side(self) -> tuple[float, float, bool]:
        """(z_low, z_high, mirrored): [low, high] in std from the mean; an interval above the mean
        is drawn as its mirror image below it, where the CDF keeps its precision (above the mean
        it rounds to 1.0 8.3 std out, and every draw would be the interval's low end)."""
        z_low, z_high = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return (-z_high, -z_low, True) if z_low > 0.0 else (z_low, z_high, False)

    def truncated_mass(self) -> float:
        """The probability the untruncated normal puts on [low, high]."""
        z_low, z_high, _ = self._lower_side()
        return _phi(z_high) - _phi(z_low)


_STANDARD_NORMAL = NormalDist()


def _phi(z: float) -> float:
    """The standard normal CDF by erfc: relative precision kept in the lower tail down to
    1e-308 (z = -37.5); NormalDist.cdf goes through erf and is 0.0 below z = -8.3."""
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def distribution_from_config(cfg: Any, where: str) -> Distribution:
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with dist ({', '.join(DISTRIBUTIONS)}) and its parameters")
    kind = _DIST.validate(cfg.get("dist"), f"{where}.dist")
    v = DISTRIBUTION_BLOCKS[kind].validate(cfg, where)
    if kind in ("uniform", "loguniform"):
        low, high = v["low"], v["high"]
        if not high > low:
            raise ValueError(f"{where}.high: expected > low = {low}, got {high}")
        if not math.isfinite(high - low):  # rng.uniform(low, high) would draw inf or nan
            raise ValueError(f"{where}: high - low = {high} - {low} is beyond float range; no draw can span it")
        return Distribution(kind, low=low, high=high)
    if kind == "normal":
        d = Distribution(kind, mean=v["mean"], std=v["std"])
        if not math.isfinite(abs(d.mean) + 40.0 * d.std):  # a draw could overflow to inf
            raise ValueError(f"{where}.std: {d.std} with mean {d.mean} gives draws beyond float range")
        return d
    d = Distribution(kind, mean=v["mean"], std=v["std"], low=v["low"], high=v["high"])
    if not d.high > d.low:
        raise ValueError(f"{where}.high: expected > low = {d.low}, got {d.high}")
    if not all(math.isfinite((b - d.mean) / d.std) for b in (d.low, d.high)):
        raise ValueError(f"{where}: (low - mean) / std and (high - mean) / std must be finite")
    mass = d.truncated_mass()
    if not mass >= MIN_TRUNCATED_MASS:
        far = min(abs(d.low - d.mean), abs(d.high - d.mean)) / d.std
        raise ValueError(
            f"{where}: a normal of mean {d.mean:g} and std {d.std:g} puts probability {mass:.3g} on "
            f"[{d.low:g}, {d.high:g}] ({far:.1f} std from the mean), below {MIN_TRUNCATED_MASS:g}: its draws "
            "cannot be placed inside the interval; move the mean toward it or widen std"
        )
    return d


@dataclass(frozen=True)
class GridFactor:
    key: str  # dotted scenario key
    values: tuple[Any, ...]
    labels: tuple[Any, ...]  # the column value: the label of a labelled value, else the value itself


@dataclass(frozen=True)
class RandomFactor:
    """One random factor: draws columns (name -> float) and applies them to a scenario mapping."""

    name: str
    kind: str  # "value", "plant_scale", "start_pose", "disturbance", "current"
    spec: dict[str, Any] = field(default_factory=dict)

    def columns(self) -> tuple[str, ...]:
        if self.kind == "value":
            return (self.name,)
        if self.kind == "plant_scale":
            return tuple(f"plant_scale.{p}" for p in self.spec["params"])
        if self.kind == "start_pose":
            return ("start_pose.x", "start_pose.y", "start_pose.psi")
        if self.kind == "disturbance":
            return ("disturbance.scale",) if "scale" in self.spec else ()
        return ("current.speed", "current.direction")

    def draw_and_apply(self, rng: np.random.Generator, data: dict[str, Any]) -> dict[str, float]:
        """Draw this factor for one run, write it into the scenario mapping, return its columns."""
        s = self.spec
        if self.kind == "value":
            value = s["dist"].draw(rng)
            if s["relative"]:
                value = _get_dotted(data, self.name, f"random.{self.name}") * (1.0 + value)
            set_dotted(data, self.name, value)
            return {self.name: value}
        if self.kind == "plant_scale":
            vessel = data["vessel"] if isinstance(data["vessel"], dict) else {"file": data["vessel"]}
            data["vessel"] = vessel
            scale = dict(vessel.get("plant_scale") or {})
            out = {}
            for p, draw in zip(s["params"], s["dist"].draws(rng, len(s["params"])), strict=True):
                factor = 1.0 + draw  # relative perturbation of the plant only
                scale[p] = scale.get(p, 1.0) * factor
                out[f"plant_scale.{p}"] = factor
            vessel["plant_scale"] = scale
            return out
        if self.kind == "start_pose":
            x0, y0, psi0 = (float(v) for v in data["start_pose"])
            if "box" in s:
                (xl, xh), (yl, yh) = s["box"]["x"], s["box"]["y"]
                dx, dy = float(rng.uniform(xl, xh)), float(rng.uniform(yl, yh))
            else:  # uniform over the disk: radius sqrt(U) R
                rho = s["radius"] * math.sqrt(float(rng.uniform()))
                phi = float(rng.uniform(-math.pi, math.pi))
                dx, dy = rho * math.cos(phi), rho * math.sin(phi)
            pl, ph = s["psi"]
            dpsi = float(rng.uniform(pl, ph)) if ph > pl else 0.0
            pose = [x0 + dx, y0 + dy, psi0 + dpsi]
            data["start_pose"] = pose
            return {"start_pose.x": pose[0], "start_pose.y": pose[1], "start_pose.psi": pose[2]}
        if self.kind == "disturbance":
            return _scale_disturbance(data, s, rng)
        speed = s["speed"].draw(rng)
        direction = s["direction"].draw(rng)  # rad, NED: 0 = flowing north (x), pi/2 = east (y)
        data["current"] = {"V_x": speed * math.cos(direction), "V_y": speed * math.sin(direction)}
        return {"current.speed": speed, "current.direction": direction}


def _scale_disturbance(data: dict[str, Any], s: Mapping[str, Any], rng: np.random.Generator) -> dict[str, float]:
    """Bias and amplitudes of every axis times a drawn scale; optionally a uniform random phase per term."""
    dist = copy_plain(data.get("disturbance") or {"type": "none"})
    scale = s["scale"].draw(rng) if "scale" in s else 1.0
    kind = dist.get("type")
    if kind == "constant":
        for axis in ("f_u", "f_v", "f_r"):
            if axis in dist:
                dist[axis] = float(dist[axis]) * scale
    elif kind == "sinusoids":
        for axis in ("f_u", "f_v", "f_r"):
            block = dist.get(axis)
            if not isinstance(block, dict):
                continue
            if "bias" in block:
                block["bias"] = float(block["bias"]) * scale
            for term in block.get("terms") or []:
                if isinstance(term, dict):
                    term["amplitude"] = float(term["amplitude"]) * scale
                    if s["random_phases"]:
                        term["phase"] = float(term.get("phase", 0.0)) + float(rng.uniform(0.0, 2.0 * math.pi))
    data["disturbance"] = dist
    return {"disturbance.scale": scale} if "scale" in s else {}


def _get_dotted(data: Mapping[str, Any], dotted: str, where: str) -> float:
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ValueError(f"{where}.relative: the base scenario has no {dotted} to perturb")
        node = node[part]
    return require_number(node, f"{where}: base value of {dotted}")


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise ValueError(f"{where}: expected [low, high]")
    lo, hi = require_number(value[0], f"{where}[0]"), require_number(value[1], f"{where}[1]")
    if hi < lo:
        raise ValueError(f"{where}: expected low <= high, got [{lo}, {hi}]")
    return lo, hi


def random_factor_from_config(name: str, cfg: Any, where: str) -> RandomFactor:
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping")
    if name == "plant_scale":
        check_keys(cfg, required=("dist",), optional=("params", "low", "high", "mean", "std"), where=where)
        params = cfg.get("params", "all")
        if params == "all":
            params = list(PLANT_PARAMETERS)
        if not isinstance(params, list) or not params:
            raise ValueError(f"{where}.params: expected 'all' or a list of vessel parameters")
        for p in params:
            if p not in PLANT_PARAMETERS:
                raise ValueError(
                    f"{where}.params: unknown vessel parameter {p!r}; expected {', '.join(PLANT_PARAMETERS)}"
                )
        dist = distribution_from_config({k: v for k, v in cfg.items() if k != "params"}, where)
        return RandomFactor(name, "plant_scale", {"params": tuple(params), "dist": dist})
    if name == "start_pose":
        check_keys(cfg, optional=("box", "disk"), where=where)
        if ("box" in cfg) == ("disk" in cfg):
            raise ValueError(f"{where}: expected exactly one of box or disk")
        if "box" in cfg:
            box = cfg["box"]
            if not isinstance(box, Mapping):
                raise ValueError(f"{where}.box: expected a mapping with x, y, psi offsets [low, high]")
            check_keys(box, required=("x", "y"), optional=("psi",), where=f"{where}.box")
            spec: dict[str, Any] = {
                "box": {"x": _pair(box["x"], f"{where}.box.x"), "y": _pair(box["y"], f"{where}.box.y")},
                "psi": _pair(box.get("psi", [0.0, 0.0]), f"{where}.box.psi"),
            }
        else:
            disk = cfg["disk"]
            if not isinstance(disk, Mapping):
                raise ValueError(f"{where}.disk: expected a mapping with radius (m) and optional psi")
            check_keys(disk, required=("radius",), optional=("psi",), where=f"{where}.disk")
            spec = {
                "radius": require_number(disk["radius"], f"{where}.disk.radius", minimum=0.0, exclusive=True),
                "psi": _pair(disk.get("psi", [0.0, 0.0]), f"{where}.disk.psi"),
            }
        return RandomFactor(name, "start_pose", spec)
    if name == "disturbance":
        check_keys(cfg, optional=("scale", "random_phases"), where=where)
        phases = cfg.get("random_phases", False)
        if not isinstance(phases, bool):
            raise ValueError(f"{where}.random_phases: expected true or false, got {phases!r}")
        spec = {"random_phases": phases}
        if "scale" in cfg:
            spec["scale"] = distribution_from_config(cfg["scale"], f"{where}.scale")
        if not phases and "scale" not in cfg:
            raise ValueError(f"{where}: expected scale and/or random_phases: true")
        return RandomFactor(name, "disturbance", spec)
    if name == "current":
        check_keys(cfg, required=("speed", "direction"), where=where)
        return RandomFactor(
            name,
            "current",
            {
                "speed": distribution_from_config(cfg["speed"], f"{where}.speed"),
                "direction": distribution_from_config(cfg["direction"], f"{where}.direction"),
            },
        )
    relative = cfg.get("relative", False)
    if not isinstance(relative, bool):
        raise ValueError(f"{where}.relative: expected true or false, got {relative!r}")
    dist = distribution_from_config({k: v for k, v in cfg.items() if k != "relative"}, where)
    return RandomFactor(name, "value", {"dist": dist, "relative": relative})


@dataclass(frozen=True)
class Campaign:
    name: str
    path: Path  # the campaign file
    text: str  # its contents (kept beside the results)
    bases: dict[str, tuple[dict[str, Any], Path]]  # base label -> (scenario mapping with `set` applied, its dir)
    seed: int
    runs: int
    paired: tuple[str, ...]  # grid factor keys whose cells share draws
    grid: tuple[GridFactor, ...]
    random: tuple[RandomFactor, ...]

    @property
    def cells(self) -> int:
        return math.prod(len(g.values) for g in self.grid)

    @property
    def total(self) -> int:
        return self.cells * self.runs

    def cell_indices(self, cell: int) -> tuple[int, ...]:
        """The position of each grid factor's value in cell ``cell`` (last factor fastest)."""
        out = []
        for g in reversed(self.grid):
            cell, j = divmod(cell, len(g.values))
            out.append(j)
        return tuple(reversed(out))

    def factor_columns(self) -> tuple[str, ...]:
        return tuple(g.key for g in self.grid) + tuple(c for f in self.random for c in f.columns())

    def expand(self, index: int) -> tuple[dict[str, Any], dict[str, Any]]:
        """(scenario mapping, factor columns) of run ``index``."""
        return self._mapping(index, draws=True)

    def _mapping(self, index: int, draws: bool) -> tuple[dict[str, Any], dict[str, Any]]:
        """``expand``; without ``draws``, the run's cell before its random factors (and no columns of theirs)."""
        if not 0 <= index < self.total:
            raise ValueError(f"--index: expected 0 <= index < {self.total} (runs in {self.path.name}), got {index}")
        cell, replicate = divmod(index, self.runs)
        pos = self.cell_indices(cell)
        data = copy_plain(self.base_of(index)[0])
        columns: dict[str, Any] = {}
        for g, j in zip(self.grid, pos, strict=True):
            if g.key != SCENARIO_FACTOR:
                set_dotted(data, g.key, copy.deepcopy(g.values[j]))
            columns[g.key] = g.labels[j]
        for position, factor in enumerate(self.random if draws else ()):
            columns.update(factor.draw_and_apply(self._stream(index, position), data))
        data["name"], data["description"] = self._title(index)
        return data, columns

    def _stream(self, index: int, position: int) -> np.random.Generator:
        """The stream of random factor ``position`` in run ``index`` (the module doc's spawn key)."""
        cell, replicate = divmod(index, self.runs)
        pos = self.cell_indices(cell)
        unpaired = tuple(j for g, j in zip(self.grid, pos, strict=True) if g.key not in self.paired)
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(replicate, *unpaired, position)))

    def _title(self, index: int) -> tuple[str, str]:
        """The name and description of run ``index``."""
        cell, replicate = divmod(index, self.runs)
        return (
            f"{self.name}_{index:05d}",
            f"run {index} of campaign {self.name} ({self.path.name}): cell {cell}, replicate {replicate}",
        )

    def base_of(self, index: int) -> tuple[dict[str, Any], Path]:
        """The base scenario (mapping, directory) of run ``index``."""
        for g, j in zip(self.grid, self.cell_indices(index // self.runs), strict=True):
            if g.key == SCENARIO_FACTOR:
                return self.bases[str(g.labels[j])]
        return self.bases[""]

    def scenario(self, index: int) -> tuple[Scenario, dict[str, Any]]:
        """Run ``index``'s scenario and factor columns: ``scenario_from_dict`` of ``expand(index)``, or, when
        plant_scale is the only random factor, the run's cell validated once and its plant scaled."""
        derived = self._scaled_cell(index)
        if derived is not None:
            return derived
        data, columns = self.expand(index)
        return scenario_from_dict(data, self.base_of(index)[1], where=f"run {index}", owned=True), columns

    def _scaled_cell(self, index: int) -> tuple[Scenario, dict[str, Any]] | None:
        """Run ``index`` as its cell's scenario with the run's plant (None: not a campaign of that kind).

        The runs of a cell differ only in the vessel block's plant_scale (and name and description), and
        in a scenario only the plant depends on it (but plant_thrusters: then not here): the plant is the
        cell's design (``vessel_setup``'s of the cell's block, once) scaled by the run's factors, validated
        and scaled as ``vessel_setup`` does them, the manifest the cell's with the run's block, name and
        description (its other blocks are the cell's own mappings, shared by the cell's runs: read them,
        never write them); the scenario equals ``scenario_from_dict`` of ``expand(index)`` field for
        field (tests/unit/test_campaign_derived.py). A cell that does not build leaves its runs to it."""
        if not 0 <= index < self.total or any(f.kind != "plant_scale" for f in self.random):
            return None
        cell = self._cell(index // self.runs)
        if cell is None:
            return None
        scenario, vessel_cfg, columns, design = cell
        part = {"vessel": copy_plain(vessel_cfg)}
        columns = dict(columns)
        for position, factor in enumerate(self.random):
            columns.update(factor.draw_and_apply(self._stream(index, position), part))
        vcfg = part["vessel"]
        block = {"file": vcfg} if isinstance(vcfg, str) else vcfg  # as scenario_from_dict reads it
        # the block's file, overrides and damping model are the cell's, validated with it (``design``): only
        # the factors are the run's, checked by VESSEL's own plant_scale rule, then as vessel_setup scales
        where = f"run {index}.vessel.plant_scale"
        plant = plant_scaled(design, VESSEL["plant_scale"].validate(block.get("plant_scale"), where), where)
        block["damping_model"] = block.get("damping_model", "full")
        raw = dict(scenario.raw)  # the cell's blocks shared, read-only (a deep copy was ~40 % of a run's build)
        raw["name"], raw["description"] = self._title(index)
        raw["vessel"] = vcfg
        run = replace(
            scenario,
            name=raw["name"],
            raw=raw,
            controller_cfg=raw["controller"],
            vessel=plant,
            model_vessel=design if plant is not design else None,
        )
        return run, columns

    def _cell(self, cell: int) -> tuple[Scenario, Any, dict[str, Any], VesselParams] | None:
        """(scenario, vessel block, grid columns, design vessel) of a cell before its random factors, built
        once per process (the last CELLS_KEPT cells); None when it does not build or has plant_thrusters."""
        kept: dict[int, Any] = self.__dict__.setdefault("_cells", {})
        entry = kept.get(cell, kept)  # the dict itself for "not built" (a worker's threads may clear it meanwhile)
        if entry is kept:
            index = cell * self.runs
            data, columns = self._mapping(index, draws=False)
            vessel_cfg = copy_plain(data["vessel"])
            try:
                scenario = scenario_from_dict(data, self.base_of(index)[1], where=f"cell {cell}", owned=True)
            except Exception:  # each run then builds (and is refused) on its own, as before
                scenario = None
            # the design: vessel_setup's of the cell's block (scenario_from_dict keeps it as design_vessel)
            usable = scenario is not None and scenario.plant_thrusters is None
            entry = (scenario, vessel_cfg, columns, scenario.design_vessel) if usable and scenario else None
            if len(kept) >= CELLS_KEPT:
                kept.clear()
            kept[cell] = entry
        return entry

    def __getstate__(self) -> dict[str, Any]:
        """The fields alone: the cells built are this process's (a Dask worker builds its own)."""
        return {k: v for k, v in self.__dict__.items() if k != "_cells"}

    def scenario_yaml(self, index: int) -> str:
        """Run ``index`` as a standalone scenario file (floats written to round-trip exactly)."""
        data, _ = self.expand(index)
        return yaml.safe_dump(_portable(data, self.base_of(index)[1]), sort_keys=False)

    def reproduce_command(self, index: int) -> str:
        """The shell command that reproduces run ``index`` (the campaign file relative to the working
        directory when it lies below it, so that a report shows no machine's absolute path)."""
        try:
            shown = str(self.path.resolve().relative_to(Path.cwd().resolve()))
        except ValueError:  # elsewhere
            shown = str(self.path)
        return f"iqv-campaign expand {shown} --index {index} > run_{index:05d}.yaml && iqv-offline run_{index:05d}.yaml"


def _portable(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """The vessel file as a name when config/vessels finds the same file, else an absolute path."""
    data = copy.deepcopy(data)
    vessel = data["vessel"] if isinstance(data["vessel"], dict) else {"file": data["vessel"]}
    data["vessel"] = vessel
    here = resolve_config_file(vessel["file"], "vessels", base_dir).resolve()
    try:
        by_name = resolve_config_file(vessel["file"], "vessels").resolve()
    except ValueError:
        by_name = None
    if by_name != here:
        vessel["file"] = str(here)
    return data


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file (every grid cell is checked as a scenario)."""
    p = resolve_config_file(path, "campaigns")
    where = str(path)
    data = load_yaml_mapping(p)
    top = CAMPAIGN.validate(data, where)  # the keys and their values (grid and random read below)
    name = top["name"]
    sets = top["set"] or {}
    grid_cfg = top["grid"] or {}
    if ("base" in data) == (SCENARIO_FACTOR in grid_cfg):
        raise ValueError(f"{where}.base: expected a base scenario file, or a grid factor {SCENARIO_FACTOR} (not both)")

    def load_base(name: Any, w: str) -> tuple[dict[str, Any], Path]:
        if not isinstance(name, str):
            raise ValueError(f"{w}: expected a scenario file name, got {name!r}")
        try:
            base_path = resolve_config_file(name, "scenarios", p.parent)
        except ValueError as exc:
            raise ValueError(f"{w}: {exc}") from exc
        base, base_dir = load_scenario_dict(base_path)
        for key, value in sets.items():
            set_dotted(base, str(key), copy.deepcopy(value))
        return base, base_dir

    bases: dict[str, tuple[dict[str, Any], Path]] = {}
    if "base" in data:
        bases[""] = load_base(data["base"], f"{where}.base")
    seed, runs = top["seed"], top["runs"]

    cells = math.prod(len(v) if isinstance(v, (list, dict)) else 1 for v in grid_cfg.values())
    if cells > MAX_CELLS:
        raise ValueError(f"{where}.grid: {cells} cells (the product of the factors' lengths), more than {MAX_CELLS}")
    if cells * runs > MAX_RUNS:
        raise ValueError(
            f"{where}.runs: {cells} cells x {runs} runs = {cells * runs} runs, more than {MAX_RUNS} in one campaign"
        )
    grid = []
    for key, values in grid_cfg.items():
        w = f"{where}.grid.{key}"
        labels: tuple[Any, ...]  # strings for a mapping, else the values themselves (GridFactor.labels)
        if isinstance(values, dict) and values:
            labels, vals = tuple(str(k) for k in values), tuple(values.values())
        elif isinstance(values, list) and values:
            vals = tuple(values)
            labels = tuple(
                v if isinstance(v, (int, float, str, bool)) else yaml.safe_dump(v, default_flow_style=True).strip()
                for v in vals
            )
        else:
            raise ValueError(f"{w}: expected a non-empty list of values or a mapping label: value")
        if len(set(map(str, labels))) != len(labels):
            raise ValueError(f"{w}: values (or labels) must be distinct")
        if key == SCENARIO_FACTOR:  # base scenario files; the label is the file's stem unless given
            if isinstance(values, list):
                labels = tuple(Path(str(v)).stem for v in vals)
            for label, v in zip(labels, vals, strict=True):
                bases[str(label)] = load_base(v, f"{w}[{label}]")
        grid.append(GridFactor(str(key), vals, labels))

    paired_cfg = top["paired"]
    if paired_cfg is True:
        paired = tuple(g.key for g in grid)
    elif paired_cfg is False:
        paired = ()
    elif all(k in grid_cfg for k in paired_cfg):
        paired = tuple(paired_cfg)
    else:
        raise ValueError(f"{where}.paired: expected true, false or a list of grid factor keys ({', '.join(grid_cfg)})")

    random_cfg = top["random"] or {}
    random = tuple(random_factor_from_config(str(k), v, f"{where}.random.{k}") for k, v in random_cfg.items())
    clash = set(grid_cfg) & {k for k in random_cfg if k not in SPECIAL_FACTORS}
    if clash:
        raise ValueError(f"{where}.random: {', '.join(sorted(clash))} is also a grid factor")

    campaign = Campaign(
        name=name,
        path=p,
        text=p.read_text(encoding="utf-8"),
        bases=bases,
        seed=seed,
        runs=runs,
        paired=paired,
        grid=tuple(grid),
        random=random,
    )
    # each grid cell must be a valid scenario (the first replicate's draws)
    for cell in range(campaign.cells):
        campaign.scenario(cell * runs)
    return campaign


def grid_values(campaign: Campaign) -> dict[str, list[Any]]:
    """Grid factor key -> its column values in file order."""
    return {g.key: list(g.labels) for g in campaign.grid}


def cell_label(campaign: Campaign, cell: int) -> str:
    return (
        ", ".join(f"{g.key}={g.labels[j]}" for g, j in zip(campaign.grid, campaign.cell_indices(cell), strict=True))
        or "all"
    )
