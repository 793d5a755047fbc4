"""The tuning file: Optuna searches a controller's gains over a training campaign.

A tuning file (config/tuning/*.yaml, schema and usage in docs/tuning-command.md)
names the controller type, the gains to tune with their ranges (log scale for
gains spanning decades), the fixed ones, the paper's gains to compare with, a
training campaign (randomised conditions, see docs/campaigns.md) and a held-out
campaign with a different seed, the objective and the search.

This module holds the tuning file's schema, loaded once into a ``TuningSpec``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iqv_controller.factory import CONTROLLER_OPTIONS as FACTORY_OPTIONS
from iqv_controller.factory import (
    CONTROLLER_TYPES,
    IQV_ONLY_OPTIONS,
    ControllerSpec,
    controller_spec,
    gains_block,
    gains_from_file,
)
from iqv_metrics.campaigns.spec import Campaign, load_campaign
from iqv_metrics.scenario import Scenario, scenario_from_dict, set_dotted
from iqv_metrics.tuning.stability import StabilityGuard, guard_from_config
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.validation import check_keys, load_yaml_mapping, require_choice, require_number

TOP_KEYS_REQUIRED = ("name", "controller", "gains", "train", "heldout")
TOP_KEYS_OPTIONAL = (
    "description",
    "fixed",
    "baseline",
    "objective",
    "search",
    "scenarios",
    "stability",
    "conditions",
)
#: Gains a tuning may search or fix, per controller type (gamma_mode/delta_* stay at their defaults unless fixed).
GAIN_BLOCKS = {kind: gains_block(kind) for kind in CONTROLLER_TYPES}
TUNABLE_GAINS = {kind: tuple(f.name for f in block.fields if f.kind == "number") for kind, block in GAIN_BLOCKS.items()}
#: Keys of the controller block besides type and gains that a tuning may set.
CONTROLLER_OPTIONS = {
    "iqv": tuple(f.name for f in FACTORY_OPTIONS.fields if f.name != "type"),
    "cl": tuple(f.name for f in FACTORY_OPTIONS.fields if f.name != "type" and f.name not in IQV_ONLY_OPTIONS),
}
SAMPLERS = ("tpe", "cmaes")
#: Most trials in one tuning (search.trials): a trial of the shipped files costs about 3 s of CPU, so
#: 10,000 are some 8 hours on 2 cores, and the sampler's work grows with the history it keeps.
MAX_TRIALS = 10_000
#: Most trials asked at once (search.batch).
MAX_BATCH = 1_000
#: Most runs in the training or the held-out campaign (cells x runs): every trial runs all of the
#: training runs, and both sets are built as scenarios in memory when the study starts.
MAX_TUNING_RUNS = 10_000
#: The paper's eight scenarios (Tables 2/3).
PAPER_SCENARIOS = tuple(
    f"{v}_{t}_{d}.yaml" for v in ("sirene", "kambara") for t in ("linear", "cycloid") for d in ("const", "var")
)
#: Metrics kept per run in the results (eq. (68) and the limit report).
RUN_METRICS = ("RMS_e", "MIAC_tu", "MIAC_tr", "MIA_xE", "MIA_yE", "MIA_psie", "Km")
STUDY_FILE = "study.journal"


@dataclass(frozen=True)
class GainRange:
    name: str
    low: float
    high: float
    log: bool


@dataclass(frozen=True)
class Objective:
    rms_weight: float = 1.0  # per m of RMS ||e||
    miac_weight: float = 0.1  # per unit of MIAC / thrust limit, summed over tau_u and tau_r
    above_limit_weight: float = 0.01  # per s with |tau_u| or |tau_r| above its limit
    diverged_penalty: float = 10.0  # the cost of a diverged (or rejected) run
    percentile: float | None = None  # None: the mean over runs; else this percentile (robust form)
    after: float = 0.0  # s: every run scored from this time on (the start from rest skipped)
    saturated_weight: float = 0.0  # per unit fraction of the scored time with the command saturated (any axis)

    def describe(self) -> str:
        stat = "mean" if self.percentile is None else f"p{self.percentile:g}"
        return (
            f"{stat} over runs of {self.rms_weight:g} RMS||e|| + {self.miac_weight:g} (MIAC_tu/tau_u_max + "
            f"MIAC_tr/tau_r_max) + {self.above_limit_weight:g}/s above a thrust limit"
            + (f" + {self.saturated_weight:g} x the fraction of time saturated" if self.saturated_weight else "")
            + (f", from t = {self.after:g} s on" if self.after else "")
            + "; "
            f"a diverged run costs {self.diverged_penalty:g}"
        )

    def aggregate(self, costs: Sequence[float]) -> float:
        """The trial's objective from its runs' costs."""
        c = np.asarray(costs, dtype=float)
        if self.percentile is None:
            return float(np.mean(c))
        return float(np.percentile(c, self.percentile))


@dataclass(frozen=True)
class RunSet:
    """A campaign's runs as validated scenarios; each trial swaps in its own controller block.

    The scenarios are built once (vessel files parsed, trajectories and
    disturbances constructed), so a trial costs only its closed-loop runs.
    """

    name: str
    scenarios: tuple[Scenario, ...]

    def scenario(self, i: int, controller: ControllerSpec) -> Scenario:
        """Run ``i`` with this (validated) controller."""
        cfg = controller.to_config()
        return dataclasses.replace(
            self.scenarios[i],
            controller=controller,
            controller_cfg=cfg,
            raw={**self.scenarios[i].raw, "controller": cfg},
        )


@dataclass(frozen=True)
class TuningSpec:
    name: str
    path: Path
    text: str
    description: str
    controller_type: str
    options: dict[str, Any]  # W, anti_windup, ... of the controller block
    space: tuple[GainRange, ...]
    fixed: dict[str, float]
    baseline: dict[str, float]  # the paper's gains, the comparison
    train: Campaign
    heldout: Campaign
    objective: Objective
    sampler: str
    seed: int
    trials: int
    batch: int
    start_from_baseline: bool
    scenarios: tuple[Path, ...]
    stability: StabilityGuard = StabilityGuard()  # the linearised loop's check of every trial (tuning.stability)

    def controller_block(self, gains: Mapping[str, float]) -> dict[str, Any]:
        return {"type": self.controller_type, **copy.deepcopy(self.options), "gains": dict(gains)}

    def gains_of(self, params: Mapping[str, float]) -> dict[str, float]:
        """The full gain set of a trial: the fixed gains and the searched ones, in a stable order."""
        values = dict(self.fixed)
        for g in self.space:
            values[g.name] = float(params[g.name])
        order = TUNABLE_GAINS[self.controller_type]
        return {k: values[k] for k in sorted(values, key=lambda k: order.index(k) if k in order else len(order))}

    @property
    def base(self) -> dict[str, Any]:
        """The training campaign's base scenario (of its first run; every base has the same vessel)."""
        return self.train.base_of(0)[0]

    @property
    def base_dir(self) -> Path:
        return self.train.base_of(0)[1]

    @property
    def vessel_file(self) -> str:
        return _vessel_name(self.base)


# --------------------------------------------------------------------------- loading
def _gain_range(name: str, cfg: Any, where: str, positive: bool) -> GainRange:
    if isinstance(cfg, list):
        if len(cfg) != 2:
            raise ValueError(f"{where}: expected [low, high] or {{low, high, log}}")
        cfg = {"low": cfg[0], "high": cfg[1]}
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected [low, high] or {{low, high, log}}")
    check_keys(cfg, required=("low", "high"), optional=("log",), where=where)
    low = require_number(cfg["low"], f"{where}.low")
    high = require_number(cfg["high"], f"{where}.high")
    log = cfg.get("log", False)
    if not isinstance(log, bool):
        raise ValueError(f"{where}.log: expected true or false, got {log!r}")
    if positive and not low > 0.0:
        raise ValueError(f"{where}.low: expected > 0 ({name} must be positive), got {low}")
    if low < 0.0:
        raise ValueError(f"{where}.low: expected >= 0 ({name} must be non-negative), got {low}")
    if log and not low > 0.0:
        raise ValueError(f"{where}.low: expected > 0 on a log scale, got {low}")
    if not high > low:
        raise ValueError(f"{where}.high: expected > low = {low}, got {high}")
    return GainRange(name, low, high, log)


def _check_gain_names(names: Sequence[str], ctype: str, where: str) -> None:
    allowed = TUNABLE_GAINS[ctype]
    for n in names:
        if n not in allowed:
            raise ValueError(
                f"{where}.{n}: unknown gain of the {ctype} controller; expected one of {', '.join(allowed)}"
            )


def _float_gains(cfg: Any, where: str) -> dict[str, float]:
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping of gain: value")
    return {str(k): require_number(v, f"{where}.{k}") for k, v in cfg.items()}


def with_conditions(campaign: Campaign, conditions: Any, where: str) -> Campaign:
    """The campaign with scenario keys (``dotted.key: value``, e.g. ``sensors: {...}``) set on every base
    (after the campaign's own ``set``); each base is checked as a scenario, errors naming the key."""
    if conditions is None:
        return campaign
    if not isinstance(conditions, Mapping) or not conditions:
        raise ValueError(
            f"{where}: expected a mapping of scenario keys (e.g. sensors, control_period), got {conditions!r}"
        )
    bases = {}
    for label, (base, base_dir) in campaign.bases.items():
        data = copy.deepcopy(base)
        for key, value in conditions.items():
            set_dotted(data, str(key), copy.deepcopy(value))
        try:
            scenario_from_dict(copy.deepcopy(data), base_dir, where=where)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        bases[label] = (data, base_dir)
    return dataclasses.replace(campaign, bases=bases)


def _campaign_ref(cfg: Any, where: str, tuning_dir: Path) -> tuple[Campaign, dict[str, Any]]:
    """A campaign given as a file name, or {campaign: FILE, seed: N, runs: N} (seed/runs override the file's)."""
    if isinstance(cfg, str):
        cfg = {"campaign": cfg}
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a campaign file name or {{campaign: FILE, seed: N, runs: N}}")
    check_keys(cfg, required=("campaign",), optional=("seed", "runs"), where=where)
    try:
        path = resolve_config_file(str(cfg["campaign"]), "tuning", tuning_dir)
    except ValueError:
        try:
            path = resolve_config_file(str(cfg["campaign"]), "campaigns")
        except ValueError as exc:
            raise ValueError(f"{where}.campaign: {exc}") from None
    try:
        campaign = load_campaign(path)
    except ValueError as exc:
        raise ValueError(f"{where}.campaign ({path.name}): {exc}") from None
    changes: dict[str, Any] = {}
    for key in ("seed", "runs"):
        if key in cfg:
            v = cfg[key]
            if key == "runs" and (isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_TUNING_RUNS):
                raise ValueError(f"{where}.runs: expected an integer in [1, {MAX_TUNING_RUNS}], got {v!r}")
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{where}.seed: expected a non-negative integer, got {v!r}")
            changes[key] = v
    if changes:
        campaign = dataclasses.replace(campaign, **changes)
    if campaign.total > MAX_TUNING_RUNS:
        raise ValueError(
            f"{where}: campaign {campaign.name} has {campaign.total} runs, more than the {MAX_TUNING_RUNS} of a tuning"
        )
    for factor in campaign.random:
        if factor.name.startswith("controller.gains") or factor.name == "controller.type":
            raise ValueError(f"{where}: campaign {campaign.name} randomises {factor.name}, which the tuning sets")
    return campaign, dict(cfg)


def _objective(cfg: Any, where: str) -> Objective:
    if cfg is None:
        return Objective()
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping")
    check_keys(
        cfg,
        optional=(
            "statistic",
            "percentile",
            "rms_weight",
            "miac_weight",
            "above_limit_weight",
            "saturated_weight",
            "diverged_penalty",
            "after",
        ),
        where=where,
    )
    stat = require_choice(cfg.get("statistic", "mean"), f"{where}.statistic", ("mean", "percentile"))
    pct = None
    if stat == "percentile":
        pct = require_number(cfg.get("percentile", 90.0), f"{where}.percentile", minimum=0.0, maximum=100.0)
    elif "percentile" in cfg:
        raise ValueError(f"{where}.percentile: only with statistic: percentile")
    d = Objective()
    return Objective(
        rms_weight=require_number(cfg.get("rms_weight", d.rms_weight), f"{where}.rms_weight", minimum=0.0),
        miac_weight=require_number(cfg.get("miac_weight", d.miac_weight), f"{where}.miac_weight", minimum=0.0),
        above_limit_weight=require_number(
            cfg.get("above_limit_weight", d.above_limit_weight), f"{where}.above_limit_weight", minimum=0.0
        ),
        diverged_penalty=require_number(
            cfg.get("diverged_penalty", d.diverged_penalty), f"{where}.diverged_penalty", minimum=0.0, exclusive=True
        ),
        percentile=pct,
        after=require_number(cfg.get("after", d.after), f"{where}.after", minimum=0.0),
        saturated_weight=require_number(
            cfg.get("saturated_weight", d.saturated_weight), f"{where}.saturated_weight", minimum=0.0
        ),
    )


def load_tuning(path: str | Path) -> TuningSpec:
    """Read and validate a tuning file (every error names its field)."""
    p = resolve_config_file(path, "tuning")
    where = str(path)
    data = load_yaml_mapping(p)
    check_keys(data, required=TOP_KEYS_REQUIRED, optional=TOP_KEYS_OPTIONAL, where=where)
    name = data["name"]
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise ValueError(f"{where}.name: expected a non-empty name without spaces or slashes, got {name!r}")

    ccfg = data["controller"]
    if isinstance(ccfg, str):
        ccfg = {"type": ccfg}
    if not isinstance(ccfg, Mapping):
        raise ValueError(f"{where}.controller: expected a type (iqv, cl) or a mapping with type and options")
    ctype = require_choice(ccfg.get("type"), f"{where}.controller.type", CONTROLLER_TYPES)
    check_keys(ccfg, required=("type",), optional=CONTROLLER_OPTIONS[ctype], where=f"{where}.controller")
    options = {k: copy.deepcopy(v) for k, v in ccfg.items() if k != "type"}

    gcfg = data["gains"]
    if not isinstance(gcfg, Mapping) or not gcfg:
        raise ValueError(f"{where}.gains: expected a non-empty mapping of gain: {{low, high, log}}")
    _check_gain_names(list(gcfg), ctype, f"{where}.gains")
    space = tuple(
        _gain_range(str(k), v, f"{where}.gains.{k}", positive=GAIN_BLOCKS[ctype][str(k)].exclusive_minimum)
        for k, v in gcfg.items()
    )
    fixed = _float_gains(data.get("fixed") or {}, f"{where}.fixed")
    _check_gain_names(list(fixed), ctype, f"{where}.fixed")
    both = sorted(set(fixed) & set(gcfg))
    if both:
        raise ValueError(f"{where}.fixed.{both[0]}: also a tuned gain (in gains)")

    train, _ = _campaign_ref(data["train"], f"{where}.train", p.parent)
    heldout, _ = _campaign_ref(data["heldout"], f"{where}.heldout", p.parent)
    # the boat's loop (sensors, latency, control period, actuators): every training and held-out run
    train = with_conditions(train, data.get("conditions"), f"{where}.conditions")
    heldout = with_conditions(heldout, data.get("conditions"), f"{where}.conditions")
    objective = _objective(data.get("objective"), f"{where}.objective")
    for campaign in (train, heldout):  # objective.after must leave part of every run to score
        for base, _ in campaign.bases.values():
            end = float(base["duration"]) - float(base["dt"])
            if objective.after > end:
                raise ValueError(
                    f"{where}.objective.after: {objective.after:g} s is not before the last step of campaign "
                    f"{campaign.name}'s runs ({end:g} s)"
                )
    if heldout.path == train.path and heldout.seed == train.seed:
        raise ValueError(f"{where}.heldout.seed: expected a seed different from the training campaign's ({train.seed})")

    train_base = train.base_of(0)[0]
    vessels = {_vessel_name(b) for b, _ in train.bases.values()} | {_vessel_name(b) for b, _ in heldout.bases.values()}
    if len(vessels) != 1:
        raise ValueError(
            f"{where}.train: the campaigns' base scenarios name several vessels ({', '.join(sorted(vessels))});"
            " a tuning is for one vessel"
        )
    base_ctrl = train_base.get("controller") or {}
    base_gains = base_ctrl.get("gains")
    if isinstance(base_gains, str) and base_ctrl.get("type", "iqv") == ctype:  # a gains file (config/gains)
        base_gains = gains_from_file(
            base_gains, ctype, train.base_of(0)[1], f"{where}.train: base scenario's controller.gains"
        )
    if "baseline" in data:
        cfg = data["baseline"]
        if isinstance(cfg, str):  # a gains file, e.g. kambara_iqv_eq70.yaml
            cfg = gains_from_file(cfg, ctype, p.parent, f"{where}.baseline")
        baseline = _float_gains(cfg, f"{where}.baseline")
        _check_gain_names(list(baseline), ctype, f"{where}.baseline")
    elif base_ctrl.get("type", "iqv") == ctype and isinstance(base_gains, Mapping):
        baseline = _float_gains(base_gains, f"{where}.train: base scenario's controller.gains")
    else:
        raise ValueError(f"{where}.baseline: required (the base scenario's controller is not {ctype})")
    if "W" not in options:
        options["W"] = base_ctrl.get("W", 0.2)
    for k in CONTROLLER_OPTIONS[ctype]:
        if k not in options and k in base_ctrl:
            options[k] = copy.deepcopy(base_ctrl[k])

    scfg = data.get("search") or {}
    if not isinstance(scfg, Mapping):
        raise ValueError(f"{where}.search: expected a mapping with sampler, seed, trials, batch")
    check_keys(scfg, optional=("sampler", "seed", "trials", "batch", "start_from_baseline"), where=f"{where}.search")
    sampler = require_choice(scfg.get("sampler", "tpe"), f"{where}.search.sampler", SAMPLERS)
    ints = {}
    for key, default, low, high in (("seed", 0, 0, None), ("trials", 50, 1, MAX_TRIALS), ("batch", 4, 1, MAX_BATCH)):
        v = scfg.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and v > high):
            expected = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
            raise ValueError(f"{where}.search.{key}: expected {expected}, got {v!r}")
        ints[key] = v
    start = scfg.get("start_from_baseline", True)
    if not isinstance(start, bool):
        raise ValueError(f"{where}.search.start_from_baseline: expected true or false, got {start!r}")

    scen_cfg = data.get("scenarios")
    if scen_cfg is None:
        vessel_stem = Path(_vessel_name(train_base)).stem
        names = [s for s in PAPER_SCENARIOS if s.startswith(vessel_stem + "_")] or list(PAPER_SCENARIOS)
    elif isinstance(scen_cfg, list) and all(isinstance(s, str) for s in scen_cfg):
        names = list(scen_cfg)
    else:
        raise ValueError(f"{where}.scenarios: expected a list of scenario files")
    scenarios = []
    for position, scenario_name in enumerate(names):
        try:
            scenarios.append(resolve_config_file(scenario_name, "scenarios", p.parent))
        except ValueError as exc:
            raise ValueError(f"{where}.scenarios[{position}]: {exc}") from None

    spec = TuningSpec(
        name=name,
        path=p,
        text=p.read_text(encoding="utf-8"),
        description=str(data.get("description", "")),
        controller_type=ctype,
        options=options,
        space=space,
        fixed=fixed,
        baseline=baseline,
        train=train,
        heldout=heldout,
        objective=objective,
        sampler=sampler,
        seed=ints["seed"],
        trials=ints["trials"],
        batch=ints["batch"],
        start_from_baseline=start,
        scenarios=tuple(scenarios),
        stability=guard_from_config(data.get("stability"), f"{where}.stability"),
    )
    # the controller block must be valid with the baseline and with the centre of every range
    centre = {g.name: math.sqrt(g.low * g.high) if g.log else 0.5 * (g.low + g.high) for g in space}
    for label, gains in (("baseline", baseline), ("gains", spec.gains_of(centre))):
        try:
            controller_spec(spec.controller_block(gains), "controller")
        except ValueError as exc:
            raise ValueError(f"{where}.{label}: {str(exc).replace('controller.gains.', '')}") from None
    return spec


def _vessel_name(scenario: Mapping[str, Any]) -> str:
    vessel = scenario["vessel"]
    return vessel if isinstance(vessel, str) else str(vessel["file"])


def run_set(campaign: Campaign) -> RunSet:
    """Every run of a campaign (Campaign.scenario), ready for a trial's controller block."""
    return RunSet(campaign.name, tuple(campaign.scenario(i)[0] for i in range(campaign.total)))
