"""Gain tuning: Optuna searches a controller's gains over a training campaign.

A tuning file (config/tuning/*.yaml, schema and usage in docs/tuning-command.md)
names the controller type, the gains to tune with their ranges (log scale for
gains spanning decades), the fixed ones, the paper's gains to compare with, a
training campaign (randomised conditions, see docs/campaigns.md) and a held-out
campaign with a different seed, the objective and the search.

Objective. Each run ``i`` of the training campaign, run by the offline engine
(``engine.run``) with the trial's gains, costs

    c_i = w_rms RMS(||e||)                                      eq. (68), m
        + w_miac (MIAC(tau_u)/tau_u_max + MIAC(tau_r)/tau_r_max)   dimensionless, normalised by the thrust limits
        + w_sat  (t_above(tau_u) + t_above(tau_r))                s with |tau| above its limit (RunResult.limits)

or, if the closed loop diverged (or the gains are rejected by the controller,
e.g. CL's Routh-Hurwitz condition), the divergence penalty ``P`` alone. The
trial's objective is the mean of the c_i, or a high percentile of them (the
robust form). A trial whose every run diverges scores exactly ``P``.

Reproducibility rule. Trials are asked in fixed batches of ``search.batch``
(a property of the tuning file, not of ``--workers``), evaluated in parallel,
and told in trial order; the sampler is rebuilt before every ask with a seed
derived from (search.seed, trial number). So a seeded study is a function of
the tuning file alone: ``--workers 0``, ``--workers 4`` and ``--scheduler``
give the same trials, bit for bit, and a study killed at any point and
continued with ``--resume`` ends with the same trials as an uninterrupted one
(the trials of an interrupted batch are finished, never asked again).
"""

from __future__ import annotations

import copy
import dataclasses
import fcntl
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from iqv_controller.factory import CONTROLLER_OPTIONS as FACTORY_OPTIONS
from iqv_controller.factory import CONTROLLER_TYPES, IQV_ONLY_OPTIONS, controller_from_config, gains_block
from iqv_metrics.campaigns.spec import Campaign, load_campaign
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import Scenario, scenario_from_dict
from iqv_vessel_sim.config_paths import config_dir, resolve_config_file
from iqv_vessel_sim.model import load_vessel
from iqv_vessel_sim.validation import check_keys, load_yaml_mapping, require_choice, require_number

TOP_KEYS_REQUIRED = ("name", "controller", "gains", "train", "heldout")
TOP_KEYS_OPTIONAL = ("description", "fixed", "baseline", "objective", "search", "scenarios")
#: Gains a tuning may search or fix, per controller type (gamma_mode/delta_* stay at their defaults unless fixed).
GAIN_BLOCKS = {kind: gains_block(kind) for kind in CONTROLLER_TYPES}
TUNABLE_GAINS = {kind: tuple(f.name for f in block.fields if f.kind == "number") for kind, block in GAIN_BLOCKS.items()}
#: Keys of the controller block besides type and gains that a tuning may set.
CONTROLLER_OPTIONS = {
    "iqv": tuple(f.name for f in FACTORY_OPTIONS.fields if f.name != "type"),
    "cl": tuple(f.name for f in FACTORY_OPTIONS.fields if f.name != "type" and f.name not in IQV_ONLY_OPTIONS),
}
SAMPLERS = ("tpe", "cmaes")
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

    def describe(self) -> str:
        stat = "mean" if self.percentile is None else f"p{self.percentile:g}"
        return (
            f"{stat} over runs of {self.rms_weight:g} RMS||e|| + {self.miac_weight:g} (MIAC_tu/tau_u_max + "
            f"MIAC_tr/tau_r_max) + {self.above_limit_weight:g}/s above a thrust limit; "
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

    def scenario(self, i: int, controller: Mapping[str, Any]) -> Scenario:
        """Run ``i`` with this controller block (ValueError, naming the gain, if the block is not admissible)."""
        base = self.scenarios[i]
        cfg = copy.deepcopy(dict(controller))
        where = f"{self.name} run {i}: controller"
        ctype = require_choice(cfg.get("type", "iqv"), f"{where}.type", CONTROLLER_TYPES)
        W = require_number(cfg.get("W", 0.2), f"{where}.W", minimum=0.0, maximum=0.95)
        scenario = dataclasses.replace(
            base,
            controller_type=ctype,
            W=W,
            controller_cfg=cfg,
            raw={**base.raw, "controller": cfg},
        )
        controller_from_config(scenario.design_vessel, cfg, where)  # the factory's own validation
        return scenario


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
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "seed" else 1):
                raise ValueError(
                    f"{where}.{key}: expected a {'non-negative' if key == 'seed' else 'positive'} integer, got {v!r}"
                )
            changes[key] = v
    if changes:
        campaign = dataclasses.replace(campaign, **changes)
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
        optional=("statistic", "percentile", "rms_weight", "miac_weight", "above_limit_weight", "diverged_penalty"),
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
    if "baseline" in data:
        baseline = _float_gains(data["baseline"], f"{where}.baseline")
        _check_gain_names(list(baseline), ctype, f"{where}.baseline")
    elif base_ctrl.get("type", "iqv") == ctype and isinstance(base_ctrl.get("gains"), Mapping):
        baseline = _float_gains(base_ctrl["gains"], f"{where}.train: base scenario's controller.gains")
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
    for key, default, low in (("seed", 0, 0), ("trials", 50, 1), ("batch", 4, 1)):
        v = scfg.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise ValueError(f"{where}.search.{key}: expected an integer >= {low}, got {v!r}")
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
        objective=_objective(data.get("objective"), f"{where}.objective"),
        sampler=sampler,
        seed=ints["seed"],
        trials=ints["trials"],
        batch=ints["batch"],
        start_from_baseline=start,
        scenarios=tuple(scenarios),
    )
    # the controller block must build with the baseline and with the centre of every range
    vessel = load_vessel(resolve_config_file(spec.vessel_file, "vessels", spec.base_dir))
    centre = {g.name: math.sqrt(g.low * g.high) if g.log else 0.5 * (g.low + g.high) for g in space}
    for label, gains in (("baseline", baseline), ("gains", spec.gains_of(centre))):
        try:
            controller_from_config(vessel, spec.controller_block(gains), "controller")
        except ValueError as exc:
            raise ValueError(f"{where}.{label}: {str(exc).replace('controller.gains.', '')}") from None
    return spec


def _vessel_name(scenario: Mapping[str, Any]) -> str:
    vessel = scenario["vessel"]
    return vessel if isinstance(vessel, str) else str(vessel["file"])


def run_set(campaign: Campaign) -> RunSet:
    """Every run of a campaign (Campaign.scenario), ready for a trial's controller block."""
    return RunSet(campaign.name, tuple(campaign.scenario(i)[0] for i in range(campaign.total)))


# --------------------------------------------------------------------------- evaluation
@dataclass
class RunRecord:
    """One run of one gain set: its cost and the metrics behind it."""

    index: int
    cost: float
    diverged: bool
    rejected: str | None = None  # the controller's error when the gains are not admissible
    metrics: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "cost": self.cost,
            "diverged": self.diverged,
            "rejected": self.rejected,
            **self.metrics,
        }


def run_cost(result: Any, objective: Objective) -> tuple[float, dict[str, float]]:
    """(cost, metrics) of one engine result (module docstring); the penalty when it diverged."""
    if result.diverged_at is not None:
        return objective.diverged_penalty, {"diverged_at": float(result.diverged_at)}
    m = result.metrics
    lim = result.scenario.vessel.limits
    above = {f"time_above_{e.signal}": float(e.time_above) for e in result.limits}
    t_sat = above.get("time_above_tau_u", 0.0) + above.get("time_above_tau_r", 0.0)
    cost = (
        objective.rms_weight * m["RMS_e"]
        + objective.miac_weight * (m["MIAC_tu"] / lim.tau_u_max + m["MIAC_tr"] / lim.tau_r_max)
        + objective.above_limit_weight * t_sat
    )
    metrics = {k: float(m[k]) for k in RUN_METRICS if k in m}
    metrics.update(above)
    if not math.isfinite(cost):
        return objective.diverged_penalty, metrics
    return float(cost), metrics


def evaluate_runs(
    runs: RunSet, controller: Mapping[str, Any], indices: Sequence[int], objective: Objective
) -> list[RunRecord]:
    """Run the given runs with one controller block (never raises for a bad gain set or a diverged run)."""
    out = []
    for i in indices:
        try:
            scenario = runs.scenario(i, controller)
        except ValueError as exc:
            out.append(RunRecord(i, objective.diverged_penalty, True, rejected=str(exc)))
            continue
        result = run(scenario)
        cost, metrics = run_cost(result, objective)
        out.append(RunRecord(i, cost, result.diverged_at is not None, metrics=metrics))
    return out


def _chunks(n: int, parts: int) -> list[list[int]]:
    parts = max(1, min(parts, n))
    bounds = np.linspace(0, n, parts + 1).round().astype(int)
    return [list(range(a, b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


class Evaluator:
    """Evaluates gain sets over run sets: in this process (workers = 0) or on a Dask cluster.

    Work goes out as (run set, controller block, chunk of runs) tasks; the records
    come back in run order, so the result does not depend on where a task ran.
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None) -> None:
        self.workers = workers
        self.scheduler = scheduler
        self._cluster: Any = None
        self._client: Any = None
        self._shared: dict[int, Any] = {}

    def __enter__(self) -> Evaluator:
        if self.scheduler is None and self.workers == 0:
            return self
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            with warnings.catch_warnings():  # another cluster on this machine holds the default HTTP port
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=40,  # logging.ERROR
                )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(self.scheduler, timeout="30s")
            except OSError as exc:
                raise ValueError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from exc
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    @property
    def slots(self) -> int:
        if self._client is None:
            return 1
        return max(1, sum(self._client.nthreads().values()))

    def evaluate(
        self, runs: RunSet, controllers: Sequence[Mapping[str, Any]], objective: Objective
    ) -> list[list[RunRecord]]:
        """The records of every run of ``runs`` for each controller block, in run order."""
        n = len(runs.scenarios)
        if self._client is None:
            return [evaluate_runs(runs, c, range(n), objective) for c in controllers]
        from distributed import wait

        if id(runs) not in self._shared:  # the run set goes to every worker once
            self._shared[id(runs)] = (runs, self._client.scatter(runs, broadcast=True))
        shared = self._shared[id(runs)][1]
        # about four tasks per slot over the whole batch: balanced when some trials diverge early (short
        # runs), and each task still holds several runs (~0.1-0.3 s each), so Dask's ~ms per task stays small
        per_controller = max(1, math.ceil(4 * self.slots / max(len(controllers), 1)))
        tasks = []
        for k, c in enumerate(controllers):
            for chunk in _chunks(n, per_controller):
                fut = self._client.submit(evaluate_runs, shared, c, chunk, objective, pure=False, retries=2)
                tasks.append((k, fut))
        wait([f for _, f in tasks])
        out: list[list[RunRecord]] = [[] for _ in controllers]
        for k, fut in tasks:
            out[k].extend(fut.result())
        return out


# --------------------------------------------------------------------------- the study
def trial_seed(seed: int, number: int) -> int:
    """The sampler seed before asking trial ``number`` (independent of when or where it is asked)."""
    return int(np.random.SeedSequence(seed, spawn_key=(number,)).generate_state(1)[0])


def make_sampler(kind: str, seed: int) -> Any:
    import optuna

    if kind == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed, constant_liar=True)


def distributions(spec: TuningSpec) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {g.name: FloatDistribution(g.low, g.high, log=g.log) for g in spec.space}


class _FlockLock:
    """The journal's write lock as an flock: the kernel drops it when its process dies, so a SIGKILLed
    iqv-tune leaves no stale lock (Optuna's file locks would make the next start wait out a grace period)."""

    def __init__(self, path: Path) -> None:
        self._path = path
        self._fd: int | None = None

    def acquire(self) -> bool:
        self._fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return True

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


#: Open claims on output directories (an flock held for the life of the process).
_CLAIMS: dict[Path, int] = {}


def _claim(out_dir: Path) -> None:
    """One iqv-tune per DIR: an exclusive, non-blocking flock on DIR/.iqv-tune.lock (released on exit)."""
    key = out_dir.resolve()
    if key in _CLAIMS:
        return
    fd = os.open(out_dir / ".iqv-tune.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ValueError(f"--out {out_dir}: another iqv-tune is working in this directory") from None
    _CLAIMS[key] = fd


def _repair_journal(journal: Path, n_params: int) -> None:
    """Undo what a kill left half-written, so that the resumed study is the uninterrupted one.

    Two cases, both at the end of the journal (one writer, asks are sequential): a last line cut
    short (an operation that never completed), and an ask cut between its parameter writes (a
    running trial with fewer than ``n_params`` parameters). The ask is dropped whole, so it is asked
    again, with the same seed and history, and draws the same parameters.
    """
    if not journal.is_file() or journal.stat().st_size == 0:
        return
    with open(journal, "rb+") as f:
        data = f.read()
        if not data.endswith(b"\n"):
            data = data[: data.rfind(b"\n") + 1]
            f.seek(0)
            f.truncate(len(data))
        lines = data.splitlines(keepends=True)
        ops = [json.loads(line) for line in lines]
        created = [k for k, op in enumerate(ops) if op["op_code"] == 4]  # trial id = creation order
        if not created:
            return
        last = len(created) - 1
        ask_start, state, params = created[last], ops[created[last]].get("state", 0), 0
        for k, op in enumerate(ops):
            if op.get("trial_id") != last:
                continue
            if op["op_code"] == 6:
                state = op["state"]
                if state == 0:  # an enqueued trial's ask starts here
                    ask_start, params = k, 0
            elif op["op_code"] == 5:
                params += 1
        if state != 0 or params >= n_params:
            return
        if any(op.get("trial_id", last) != last for op in ops[ask_start + 1 :]):
            raise ValueError(f"{journal}: an unfinished trial is not the last operation; cannot resume this study")
        f.seek(0)
        f.truncate(sum(len(line) for line in lines[:ask_start]))


def _storage(out_dir: Path) -> Any:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    journal = out_dir / STUDY_FILE
    lock = _FlockLock(out_dir / (STUDY_FILE + ".flock"))
    return JournalStorage(JournalFileBackend(str(journal), lock_obj=lock))  # type: ignore[arg-type]  # duck-typed


def open_study(spec: TuningSpec, out_dir: Path, resume: bool) -> Any:
    """The study in DIR/study.journal: new, or (with resume) the one there for the same tuning file."""
    import optuna

    out_dir.mkdir(parents=True, exist_ok=True)
    _claim(out_dir)
    saved = out_dir / "tuning.yaml"
    journal = out_dir / STUDY_FILE
    if journal.exists() and journal.stat().st_size > 0:
        if not resume:
            raise ValueError(
                f"--out {out_dir}: holds a study already; pass --resume to continue it, or choose another --out"
            )
        if saved.is_file() and saved.read_text(encoding="utf-8") != spec.text:
            raise ValueError(f"--out {out_dir}: holds the study of a different tuning file; choose another --out")
        _repair_journal(journal, len(spec.space))
    saved.write_text(spec.text, encoding="utf-8")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        study_name=spec.name,
        storage=_storage(out_dir),
        direction="minimize",
        load_if_exists=True,
        sampler=make_sampler(spec.sampler, trial_seed(spec.seed, 0)),
    )


def _baseline_in_space(spec: TuningSpec) -> bool:
    return all(g.name in spec.baseline and g.low <= spec.baseline[g.name] <= g.high for g in spec.space)


def _asked_trials(study: Any) -> list[Any]:
    """The trials asked so far (complete or running), by number; enqueued ones not yet asked excluded."""
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING))


def _ask(study: Any, spec: TuningSpec, dists: Mapping[str, Any]) -> Any:
    number = len(_asked_trials(study))
    study.sampler = make_sampler(spec.sampler, trial_seed(spec.seed, number))
    if not study.get_trials(deepcopy=False) and spec.start_from_baseline and _baseline_in_space(spec):
        study.enqueue_trial({g.name: spec.baseline[g.name] for g in spec.space})  # trial 0: the paper's gains
    return study.ask(dict(dists))


def _tell(study: Any, spec: TuningSpec, trial: Any, records: list[RunRecord]) -> float:
    value = spec.objective.aggregate([r.cost for r in records])
    trial.set_user_attr("diverged", sum(r.diverged for r in records))
    trial.set_user_attr("rejected", sum(r.rejected is not None for r in records))
    ok = [r.metrics["RMS_e"] for r in records if not r.diverged and "RMS_e" in r.metrics]
    trial.set_user_attr("mean_RMS_e", float(np.mean(ok)) if ok else None)
    study.tell(trial, value)
    return value


def _progress(total: int, initial: int) -> Any:
    from tqdm import tqdm

    # disable=None: quiet when stderr is not a terminal
    return tqdm(total=total, initial=initial, unit="trial", disable=None, dynamic_ncols=True, smoothing=0.1)


@dataclass
class StudyRun:
    trials: int  # complete trials in the study
    ran: int  # trials evaluated by this call
    seconds: float
    best_value: float
    best_gains: dict[str, float]


def optimise(
    spec: TuningSpec,
    out_dir: Path,
    evaluator: Evaluator,
    trials: int | None = None,
    resume: bool = False,
    on_batch: Callable[[int], None] | None = None,
) -> StudyRun:
    """Run the study to ``trials`` complete trials (the module docstring gives the batch rule)."""
    import optuna
    from optuna.trial import TrialState

    target = spec.trials if trials is None else trials
    study = open_study(spec, out_dir, resume)
    dists = distributions(spec)
    train = run_set(spec.train)
    complete = [t for t in _asked_trials(study) if t.state == TrialState.COMPLETE]
    progress = _progress(target, min(len(complete), target))
    best = min((t.value for t in complete), default=math.inf)
    if math.isfinite(best):
        progress.set_postfix(best=f"{best:.4g}")
    start = time.perf_counter()
    ran = 0
    batches = 0
    try:
        while True:
            all_trials = _asked_trials(study)
            n_complete = sum(t.state == TrialState.COMPLETE for t in all_trials)
            pending = [t for t in all_trials if t.state == TrialState.RUNNING]
            if n_complete >= target and not pending:
                break
            # finish the interrupted batch, else ask a new one (never past the target)
            n_new = 0
            if len(all_trials) % spec.batch or not pending:
                n_new = min(spec.batch - len(all_trials) % spec.batch, max(target - len(all_trials), 0))
            asked = [optuna.trial.Trial(study, t._trial_id) for t in pending]
            asked += [_ask(study, spec, dists) for _ in range(n_new)]
            if not asked:
                break
            blocks = [spec.controller_block(spec.gains_of(t.params)) for t in asked]
            results = evaluator.evaluate(train, blocks, spec.objective)
            for trial, records in sorted(zip(asked, results, strict=True), key=lambda tr: tr[0].number):
                value = _tell(study, spec, trial, records)
                best = min(best, value)
                ran += 1
                progress.update(1)
                progress.set_postfix(best=f"{best:.4g}")
            batches += 1
            if on_batch is not None:
                on_batch(batches)
    finally:
        progress.close()
    best_trial = study.best_trial
    return StudyRun(
        trials=sum(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False)),
        ran=ran,
        seconds=time.perf_counter() - start,
        best_value=float(best_trial.value),
        best_gains=spec.gains_of(best_trial.params),
    )


def load_study(out_dir: Path, name: str) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=name, storage=_storage(out_dir))


# --------------------------------------------------------------------------- the gains file
NODE_NAME = "iqv_controller"
#: Controller-block keys that are controller_node parameters of the same name.
NODE_OPTION_PARAMS = ("W", "anti_windup", "sampled_order", "integral_init", "measured_velocity", "error_rotation")


def _flow(gains: Mapping[str, float]) -> str:
    return "{" + ", ".join(f"{k}: {float(v)!r}" for k, v in gains.items()) + "}"


def gains_file_text(spec: TuningSpec, gains: Mapping[str, float], header: Sequence[str] = ()) -> str:
    """DIR/gains.yaml: the controller node's params file, whose gains line is a scenario's controller.gains."""
    base = spec.base
    vessel = base["vessel"] if isinstance(base["vessel"], dict) else {"file": base["vessel"]}
    params: list[tuple[str, Any]] = [
        ("vessel_file", Path(str(vessel["file"])).name),
        ("controller_type", spec.controller_type),
    ]
    for key in NODE_OPTION_PARAMS:
        if key in spec.options:
            params.append((key, spec.options[key]))
    if vessel.get("overrides"):
        params.append(("vessel_overrides", yaml.safe_dump(vessel["overrides"], default_flow_style=True).strip()))
    if vessel.get("damping_model", "full") != "full":
        params.append(("damping_model", vessel["damping_model"]))
    params.append(("sample_period", float(base["dt"])))
    lines = [f"# {h}" for h in header]
    lines += [
        "# As the controller node's parameters:",
        "#   controller_node --ros-args --params-file gains.yaml",
        "# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.",
        "#   iqv-offline SCENARIO.yaml --set controller.type="
        + spec.controller_type
        + " --set controller.gains=gains.yaml",
        f"{NODE_NAME}:",
        "  ros__parameters:",
    ]
    for key, value in params:
        lines.append(
            f"    {key}: {yaml.safe_dump(value, default_flow_style=True).strip().removesuffix(chr(10) + '...').strip()}"
        )
    lines.append(f"    gains: {_flow(gains)}")
    return "\n".join(lines) + "\n"


def read_gains_file(path: str | Path) -> tuple[str, dict[str, float]]:
    """(controller type, gains) of a gains file written by iqv-tune."""
    data = load_yaml_mapping(Path(path))
    try:
        params = data[NODE_NAME]["ros__parameters"]
        return str(params["controller_type"]), {str(k): float(v) for k, v in params["gains"].items()}
    except (KeyError, TypeError) as exc:
        raise ValueError(
            f"{path}: expected {NODE_NAME}.ros__parameters with controller_type and gains ({exc})"
        ) from None


# --------------------------------------------------------------------------- after the search
def evaluate_heldout(
    spec: TuningSpec, evaluator: Evaluator, gains: Mapping[str, Mapping[str, float]]
) -> dict[str, list[dict[str, Any]]]:
    """Per-run records of each named gain set on the held-out campaign (paired: the same runs)."""
    held = run_set(spec.heldout)
    names = list(gains)
    results = evaluator.evaluate(held, [spec.controller_block(gains[n]) for n in names], spec.objective)
    return {n: [r.as_dict() for r in recs] for n, recs in zip(names, results, strict=True)}


def evaluate_scenarios(spec: TuningSpec, gains: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    """Each named gain set on each of the tuning's scenarios (the paper's), full duration, in this process."""
    from iqv_metrics.scenario import load_scenario_dict

    rows = []
    for path in spec.scenarios:
        data, base_dir = load_scenario_dict(path)
        options = {k: v for k, v in spec.options.items() if k != "W"}
        for label, g in gains.items():
            ctrl = {
                "type": spec.controller_type,
                "W": data["controller"].get("W", spec.options.get("W", 0.2)),
                **options,
                "gains": dict(g),
            }
            rs = RunSet(path.stem, (scenario_from_dict(data, base_dir, where=path.name),))
            rec = evaluate_runs(rs, ctrl, [0], spec.objective)[0]
            rows.append({"scenario": path.stem, "gains": label, **rec.as_dict()})
    return rows


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    tmp.replace(path)


def iter_trials(study: Any) -> Iterator[Any]:
    from optuna.trial import TrialState

    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        if t.state == TrialState.COMPLETE:
            yield t


def repo_config_dir() -> Path | None:
    try:
        return config_dir()
    except ValueError:
        return None
