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
from iqv_metrics.tuning.stability import STABILITY, StabilityGuard, guard_from_values
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import (
    check_keys,
    parse_yaml_mapping,
    read_text_file,
    require_choice,
    require_name,
    require_number,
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


# --------------------------------------------------------------------------- the schema
#: A searched gain's range (``gains.GAIN``): ``[low, high]`` or this mapping.
GAIN_RANGE = Block(
    "gain_range",
    (
        Field(
            "low",
            None,
            "the gain's",
            "Lower end: > 0 for a gain that must be positive and on a log scale, else >= 0.",
            required=True,
        ),
        Field("high", None, "the gain's", "Upper end, > low.", required=True),
        Field("log", False, "", "Sample log-uniformly (gains spanning decades).", kind="bool"),
    ),
    "A searched gain's range.",
)
#: A campaign of the tuning (``train``, ``heldout``): a file name or this mapping.
CAMPAIGN_REF = Block(
    "campaign_ref",
    (
        Field(
            "campaign",
            None,
            "",
            "The campaign file (docs/campaigns.md): next to the tuning file, in config/tuning or in config/campaigns.",
            kind="string",
            required=True,
        ),
        Field("seed", None, "", "Overrides the campaign's root seed.", kind="integer", minimum=0),
        Field(
            "runs",
            None,
            "",
            f"Overrides the campaign's runs per grid cell; cells x runs at most {MAX_TUNING_RUNS:,}.",
            kind="integer",
            minimum=1,
            maximum=MAX_TUNING_RUNS,
        ),
    ),
    "A training or held-out campaign.",
)
STATISTICS = ("mean", "percentile")
#: statistic: percentile without a percentile.
DEFAULT_PERCENTILE = 90.0
OBJECTIVE = Block(
    "objective",
    (
        Field(
            "statistic",
            "mean",
            "",
            "The trial's objective from its runs' costs: their mean, or a percentile (the robust form).",
            kind="choice",
            choices=STATISTICS,
        ),
        Field(
            "percentile",
            None,
            "%",
            f"With statistic: percentile, which one (default {DEFAULT_PERCENTILE:g}); only with that statistic.",
            minimum=0.0,
            maximum=100.0,
        ),
        Field("rms_weight", 1.0, "1/m", "Per m of RMS ||e||.", minimum=0.0),
        Field("miac_weight", 0.1, "", "Per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max.", minimum=0.0),
        Field("above_limit_weight", 0.01, "1/s", "Per s with |tau_u| or |tau_r| above its limit.", minimum=0.0),
        Field(
            "saturated_weight",
            0.0,
            "",
            "Per unit fraction of the scored time with the command saturated (any axis).",
            minimum=0.0,
        ),
        Field(
            "diverged_penalty",
            10.0,
            "",
            "The cost of a run that diverged or whose gains the controller rejects.",
            minimum=0.0,
            exclusive_minimum=True,
        ),
        Field(
            "after",
            0.0,
            "s",
            "Every run scored from this time on (the start from rest skipped); before the runs' last step.",
            minimum=0.0,
        ),
    ),
    "What a trial costs.",
)
SEARCH = Block(
    "search",
    (
        Field(
            "sampler",
            "tpe",
            "",
            "Optuna's sampler (TPE with the constant liar, or CMA-ES).",
            kind="choice",
            choices=SAMPLERS,
        ),
        Field("seed", 0, "", "Root of the sampler's per-trial seeds.", kind="integer", minimum=0),
        Field(
            "trials",
            50,
            "",
            f"Complete trials to reach (--trials overrides), at most {MAX_TRIALS:,}.",
            kind="integer",
            minimum=1,
            maximum=MAX_TRIALS,
        ),
        Field(
            "batch",
            4,
            "",
            f"Trials asked at once and evaluated in parallel (a property of the file, not of --workers), "
            f"at most {MAX_BATCH:,}.",
            kind="integer",
            minimum=1,
            maximum=MAX_BATCH,
        ),
        Field(
            "start_from_baseline",
            True,
            "",
            "Trial 0 is the baseline (when it lies inside every range).",
            kind="bool",
        ),
    ),
    "The search.",
)


def _controller(value: Any, where: str) -> dict[str, Any]:
    """The controller type, or {type, OPTION: value}; the options' values are checked with the gains."""
    cfg = {"type": value} if isinstance(value, str) else value
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a type (iqv, cl) or a mapping with type and options")
    ctype = require_choice(cfg.get("type"), f"{where}.type", CONTROLLER_TYPES)
    check_keys(cfg, required=("type",), optional=CONTROLLER_OPTIONS[ctype], where=where)
    return copy.deepcopy(dict(cfg))


def _gain_ranges(value: Any, where: str) -> dict[str, dict[str, Any]]:
    if not isinstance(value, Mapping) or not value:
        raise ValueError(f"{where}: expected a non-empty mapping of gain: {{low, high, log}}")
    out = {}
    for name, cfg in value.items():
        w = f"{where}.{name}"
        if isinstance(cfg, list):
            if len(cfg) != 2:
                raise ValueError(f"{w}: expected [low, high] or {{low, high, log}}")
            cfg = {"low": cfg[0], "high": cfg[1]}
        if not isinstance(cfg, Mapping):
            raise ValueError(f"{w}: expected [low, high] or {{low, high, log}}")
        out[str(name)] = GAIN_RANGE.validate(cfg, w)
    return out


def _float_gains(cfg: Any, where: str) -> dict[str, float]:
    if cfg is None:
        return {}
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping of gain: value")
    return {str(k): require_number(v, f"{where}.{k}") for k, v in cfg.items()}


def _baseline(value: Any, where: str) -> str | dict[str, float]:
    if isinstance(value, str):
        return value  # a gains file, read once the controller type is known
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a gains file name (config/gains) or a mapping of gain: value")
    return _float_gains(value, where)


def _campaign_ref_cfg(value: Any, where: str) -> dict[str, Any]:
    if isinstance(value, str):
        value = {"campaign": value}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a campaign file name or {{campaign: FILE, seed: N, runs: N}}")
    return CAMPAIGN_REF.validate(value, where)


def _file_list(value: Any, where: str) -> list[str] | None:
    if value is None:
        return None  # the default
    if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
        raise ValueError(f"{where}: expected a list of scenario files")
    return list(value)


def _conditions(value: Any, where: str) -> dict[str, Any] | None:
    if value is not None and (not isinstance(value, Mapping) or not value):
        raise ValueError(f"{where}: expected a mapping of scenario keys (e.g. sensors, control_period), got {value!r}")
    return None if value is None else dict(value)


#: A tuning file (config/tuning/*.yaml); the gain names, the baseline file and the campaigns are read
#: by load_tuning once the controller type is known.
TUNING = Block(
    "tuning",
    (
        Field(
            "name",
            None,
            "",
            "The tuning's name: the study's and the default output directory out/tuning/NAME.",
            kind="custom",
            check=require_name,
            allowed="text without spaces or slashes",
            required=True,
        ),
        Field("description", None, "", "Free text, shown in the report.", kind="string"),
        Field(
            "controller",
            None,
            "",
            "The controller type, or a mapping with type and any option of the `controller` block but gains "
            "(IQV-only options for iqv).",
            kind="custom",
            check=_controller,
            allowed="`iqv` \\| `cl` \\| mapping",
            required=True,
        ),
        Field(
            "gains",
            None,
            "",
            "The searched gains, GAIN: `gain_range` or [low, high]; the names of the controller's gain block.",
            kind="custom",
            check=_gain_ranges,
            allowed="non-empty mapping gain: `gain_range`",
            required=True,
        ),
        Field(
            "fixed",
            None,
            "",
            "Gains held at these values (the gains neither searched nor fixed keep the controller's defaults).",
            kind="custom",
            check=_float_gains,
            allowed="mapping gain: number",
        ),
        Field(
            "baseline",
            None,
            "",
            "The gains to compare with: a gains file (config/gains, e.g. kambara_iqv_eq70.yaml) or gain: value; "
            "default: the training base scenario's controller.gains when its type is the tuned one.",
            kind="custom",
            check=_baseline,
            allowed="gains file name \\| mapping gain: number",
        ),
        Field(
            "train",
            None,
            "",
            "The training campaign.",
            kind="custom",
            check=_campaign_ref_cfg,
            allowed="campaign file name \\| mapping (`campaign_ref`)",
            required=True,
        ),
        Field(
            "heldout",
            None,
            "",
            "The held-out campaign, never seen by the search: another file, or the training one with another seed.",
            kind="custom",
            check=_campaign_ref_cfg,
            allowed="campaign file name \\| mapping (`campaign_ref`)",
            required=True,
        ),
        Field("objective", None, "", "What a trial costs.", kind="block", block=OBJECTIVE),
        Field("search", None, "", "The sampler, its seed and the trial counts.", kind="block", block=SEARCH),
        Field(
            "scenarios",
            None,
            "",
            "The scenarios both gain sets run on at the end (default: the paper's scenarios of the vessel).",
            kind="custom",
            check=_file_list,
            allowed="list of scenario file names",
        ),
        Field(
            "stability",
            None,
            "",
            "The linearised loop's check of every trial (absent: report only).",
            kind="block",
            block=STABILITY,
        ),
        Field(
            "conditions",
            None,
            "",
            "Scenario keys (dotted keys too) set on every training and held-out run: the boat's loop.",
            kind="custom",
            check=_conditions,
            allowed="mapping scenario key: value",
        ),
    ),
)


@dataclass(frozen=True)
class GainRange:
    name: str
    low: float
    high: float
    log: bool


@dataclass(frozen=True)
class Objective:
    """The ``objective`` block validated (the defaults are the block's, OBJECTIVE)."""

    rms_weight: float = OBJECTIVE["rms_weight"].default  # per m of RMS ||e||
    miac_weight: float = OBJECTIVE["miac_weight"].default  # per unit of MIAC / thrust limit, tau_u and tau_r summed
    above_limit_weight: float = OBJECTIVE["above_limit_weight"].default  # per s with |tau_u| or |tau_r| above limit
    diverged_penalty: float = OBJECTIVE["diverged_penalty"].default  # the cost of a diverged (or rejected) run
    percentile: float | None = None  # None: the mean over runs; else this percentile (robust form)
    after: float = OBJECTIVE["after"].default  # s: every run scored from this time on (the start from rest skipped)
    saturated_weight: float = OBJECTIVE["saturated_weight"].default  # per unit fraction of scored time saturated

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

    def study_identity(self) -> dict[str, Any]:
        """What decides a study's trials, part by part (plain data): the controller, the space, the
        fixed and baseline gains, each campaign's runs (its base scenarios with the conditions, grid,
        random factors, seed, runs), the objective, the search but its trial count, and the guard.
        Not the file's text: its comments, description, the trial count and the final scenarios may
        change, and a gains file may stand for the same baseline written inline."""

        def runs(c: Campaign) -> str:
            bases = {label: base for label, (base, _) in c.bases.items()}
            return repr((bases, c.seed, c.runs, c.paired, c.grid, c.random))

        return {
            "controller": repr((self.controller_type, sorted(self.options.items()))),
            "gains": repr(self.space),
            "fixed": repr(sorted(self.fixed.items())),
            "baseline": repr(sorted(self.baseline.items())),
            "train": runs(self.train),
            "heldout": runs(self.heldout),
            "objective": repr(self.objective),
            "search": repr((self.sampler, self.seed, self.batch, self.start_from_baseline)),
            "stability": repr(self.stability),
        }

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
def _gain_range(name: str, cfg: Mapping[str, Any], where: str, positive: bool) -> GainRange:
    """A range validated by GAIN_RANGE, checked against the gain's own bound (``positive``: > 0)."""
    low, high, log = cfg["low"], cfg["high"], cfg["log"]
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


def with_conditions(campaign: Campaign, conditions: Any, where: str) -> Campaign:
    """The campaign with scenario keys (``dotted.key: value``, e.g. ``sensors: {...}``) set on every base
    (after the campaign's own ``set``); each base is checked as a scenario, errors naming the key."""
    conditions = _conditions(conditions, where)
    if conditions is None:
        return campaign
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


def _campaign_ref(ref: Mapping[str, Any], where: str, tuning_dir: Path) -> Campaign:
    """The campaign of a validated CAMPAIGN_REF (its seed and runs, when given, override the file's)."""
    try:
        path = resolve_config_file(ref["campaign"], "tuning", tuning_dir)
    except ValueError:
        try:
            path = resolve_config_file(ref["campaign"], "campaigns")
        except ValueError as exc:
            raise ValueError(f"{where}.campaign: {exc}") from None
    try:
        campaign = load_campaign(path)
    except ValueError as exc:
        raise ValueError(f"{where}.campaign ({path.name}): {exc}") from None
    changes = {key: ref[key] for key in ("seed", "runs") if ref[key] is not None}
    if changes:
        campaign = dataclasses.replace(campaign, **changes)
    if campaign.total > MAX_TUNING_RUNS:
        raise ValueError(
            f"{where}: campaign {campaign.name} has {campaign.total} runs, more than the {MAX_TUNING_RUNS} of a tuning"
        )
    for factor in campaign.random:
        if factor.name.startswith("controller.gains") or factor.name == "controller.type":
            raise ValueError(f"{where}: campaign {campaign.name} randomises {factor.name}, which the tuning sets")
    return campaign


def _objective(cfg: Any, where: str) -> Objective:
    """The ``objective`` block (OBJECTIVE) as an Objective."""
    return _objective_from(OBJECTIVE.validate(cfg, where), where)


def _objective_from(v: Mapping[str, Any], where: str) -> Objective:
    """The Objective of a block OBJECTIVE has validated; ``percentile`` only with that statistic."""
    if v["statistic"] == "percentile":
        pct = DEFAULT_PERCENTILE if v["percentile"] is None else v["percentile"]
    elif v["percentile"] is not None:
        raise ValueError(f"{where}.percentile: only with statistic: percentile")
    else:
        pct = None
    return Objective(**{k: v[k] for k in v if k not in ("statistic", "percentile")}, percentile=pct)


def _baseline_gains(
    top: Mapping[str, Any], ctype: str, train: Campaign, tuning_dir: Path, where: str
) -> tuple[dict[str, float], dict[str, Any]]:
    """(the baseline gains, the training base scenario's controller block): the file's ``baseline`` (a gains
    file or gain: value), else the base scenario's controller.gains when its type is the tuned one."""
    base_ctrl = train.base_of(0)[0].get("controller") or {}
    cfg = top["baseline"]
    if cfg is not None:
        where = f"{where}.baseline"
    elif base_ctrl.get("type", "iqv") == ctype and base_ctrl.get("gains") is not None:
        cfg, tuning_dir = base_ctrl["gains"], train.base_of(0)[1]
        where = f"{where}.train: base scenario's controller.gains"
    else:
        raise ValueError(f"{where}.baseline: required (the base scenario's controller has no {ctype} gains)")
    if isinstance(cfg, str):  # a gains file (config/gains), e.g. kambara_iqv_eq70.yaml
        cfg = gains_from_file(cfg, ctype, tuning_dir, where)
    baseline = _float_gains(cfg, where)
    _check_gain_names(list(baseline), ctype, where)
    return baseline, base_ctrl


def _scenario_files(names: list[str] | None, vessel: str, tuning_dir: Path, where: str) -> tuple[Path, ...]:
    """The scenarios of the final check: the listed files, or the paper's of the vessel."""
    if names is None:
        stem = Path(vessel).stem
        names = [s for s in PAPER_SCENARIOS if s.startswith(stem + "_")] or list(PAPER_SCENARIOS)
    out = []
    for position, scenario_name in enumerate(names):
        try:
            out.append(resolve_config_file(scenario_name, "scenarios", tuning_dir))
        except ValueError as exc:
            raise ValueError(f"{where}[{position}]: {exc}") from None
    return tuple(out)


def _check_campaigns(train: Campaign, heldout: Campaign, objective: Objective, where: str) -> None:
    """One vessel, a held-out set the search never sees, and part of every run left to score."""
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
    vessels = {_vessel_name(b) for c in (train, heldout) for b, _ in c.bases.values()}
    if len(vessels) != 1:
        raise ValueError(
            f"{where}.train: the campaigns' base scenarios name several vessels ({', '.join(sorted(vessels))});"
            " a tuning is for one vessel"
        )


def load_tuning(path: str | Path) -> TuningSpec:
    """Read and validate a tuning file (TUNING and its blocks; every error names its field)."""
    p = resolve_config_file(path, "tuning")
    return tuning_from_text(read_text_file(p), p, str(path))


def tuning_from_text(text: str, p: Path, where: str) -> TuningSpec:
    """The tuning of ``text`` as if it were the file ``p`` (its campaigns, gains and scenario files are
    looked up next to ``p``); ``where`` names it in errors."""
    top = TUNING.validate(parse_yaml_mapping(text, where), where)
    options = dict(top["controller"])
    ctype = options.pop("type")

    ranges = top["gains"]
    _check_gain_names(list(ranges), ctype, f"{where}.gains")
    space = tuple(
        _gain_range(k, v, f"{where}.gains.{k}", positive=GAIN_BLOCKS[ctype][k].exclusive_minimum)
        for k, v in ranges.items()
    )
    fixed = top["fixed"] or {}
    _check_gain_names(list(fixed), ctype, f"{where}.fixed")
    both = sorted(set(fixed) & set(ranges))
    if both:
        raise ValueError(f"{where}.fixed.{both[0]}: also a tuned gain (in gains)")

    # the boat's loop (sensors, latency, control period, actuators): every training and held-out run
    train, heldout = (
        with_conditions(_campaign_ref(top[key], f"{where}.{key}", p.parent), top["conditions"], f"{where}.conditions")
        for key in ("train", "heldout")
    )
    objective = _objective_from(top["objective"] or OBJECTIVE.defaults(), f"{where}.objective")
    _check_campaigns(train, heldout, objective, where)
    baseline, base_ctrl = _baseline_gains(top, ctype, train, p.parent, where)
    if "W" not in options:
        options["W"] = base_ctrl.get("W", 0.2)
    for k in CONTROLLER_OPTIONS[ctype]:
        if k not in options and k in base_ctrl:
            options[k] = copy.deepcopy(base_ctrl[k])
    search = top["search"] or SEARCH.defaults()

    spec = TuningSpec(
        name=top["name"],
        path=p,
        text=text,
        description=top["description"] or "",
        controller_type=ctype,
        options=options,
        space=space,
        fixed=fixed,
        baseline=baseline,
        train=train,
        heldout=heldout,
        objective=objective,
        sampler=search["sampler"],
        seed=search["seed"],
        trials=search["trials"],
        batch=search["batch"],
        start_from_baseline=search["start_from_baseline"],
        scenarios=_scenario_files(top["scenarios"], _vessel_name(train.base_of(0)[0]), p.parent, f"{where}.scenarios"),
        stability=guard_from_values(top["stability"]),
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
