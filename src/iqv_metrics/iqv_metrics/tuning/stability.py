"""The tuning's stability check: each trial's slowest mode of the linearised loop (docs/tuning-command.md).

A trial's gains can look best on the training runs while the closed loop rings:
a lightly damped or slightly unstable mode (SIRENE's yaw sliding loop with the
paper's gains, docs/analysis.md) that a run of a few minutes does not show. For
every trial the loop is linearised (iqv_metrics.analysis) on a straight path,
without disturbance or current:

- for the nominal model: the training runs' vessel file as the plant (no
  plant_scale), the controller's (1 - W) model of it;
- for each model-error draw the training runs hold (each distinct plant of the
  campaign's plant_scale draws), when ``draws`` is on.

The slowest mode (the largest growth rate over those cases) is recorded with the
trial; ``action`` decides what a growth rate above ``max_growth`` costs:
``report`` nothing, ``reject`` the trial scores the divergence penalty,
``penalise`` adds ``penalty_weight`` per 1/s above the bound. A case without a
steady operating point counts as growing without bound (it is rejected, or
scores the penalty).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from iqv_metrics.analysis.linearize import analyze
from iqv_metrics.analysis.step_map import AnalysisError, straight_path_variant
from iqv_metrics.scenario import Scenario
from iqv_trajectory.trajectories import Linear, trajectory_from_config
from iqv_vessel_sim.schema import Block, Field


class RunSet(Protocol):
    """What the check needs of tuning.spec.RunSet (which imports this module for the guard)."""

    @property
    def name(self) -> str: ...

    @property
    def scenarios(self) -> tuple[Scenario, ...]: ...

    def scenario(self, i: int, controller: Any) -> Scenario: ...


ACTIONS = ("report", "reject", "penalise")
#: The straight path of the analysis by default: eq. (62), p_d = [0.4 t, 0.2 t].
DEFAULT_PATH = Linear(start=(0.0, 0.0), velocity=(0.4, 0.2))


def _straight_path(cfg: Any, where: str) -> Linear:
    """A linear trajectory block (``type: linear`` may be left out) with a moving reference."""
    if not isinstance(cfg, Mapping) or cfg.get("type", "linear") != "linear":
        raise ValueError(f"{where}: expected a linear trajectory block (type: linear, start, velocity)")
    built = trajectory_from_config({"type": "linear", **cfg}, where)
    assert isinstance(built, Linear)
    if math.hypot(*built.velocity) < 1e-6:
        raise ValueError(f"{where}.velocity: expected a moving reference (non-zero velocity)")
    return built


#: The tuning file's ``stability`` block.
STABILITY = Block(
    "stability",
    (
        Field(
            "max_growth",
            0.0,
            "1/s",
            "The largest growth rate Re(lambda) a trial's slowest mode may have (negative: a margin).",
        ),
        Field(
            "action",
            "report",
            "",
            "What a slowest mode above max_growth costs: nothing (`report`), the divergence penalty (`reject`), "
            "or penalty_weight per 1/s above it (`penalise`).",
            kind="choice",
            choices=ACTIONS,
        ),
        Field("penalty_weight", 1000.0, "s", "penalise: objective units added per 1/s above max_growth.", minimum=0.0),
        Field(
            "trajectory",
            None,
            "",
            "The straight path the loop is linearised on (start, velocity); default eq. (62), "
            "start [0, 0], velocity [0.4, 0.2].",
            kind="custom",
            check=_straight_path,
            allowed="mapping (`trajectory` of type `linear`, moving)",
        ),
        Field(
            "draws",
            True,
            "",
            "Also each distinct model-error draw of the training runs, not only the nominal model.",
            kind="bool",
        ),
    ),
    "The linearised loop's check of every trial.",
)


@dataclass(frozen=True)
class StabilityGuard:
    """The ``stability`` block validated (the defaults are the block's, STABILITY)."""

    max_growth: float = STABILITY["max_growth"].default  # 1/s
    action: str = STABILITY["action"].default  # report | reject | penalise
    penalty_weight: float = STABILITY["penalty_weight"].default  # penalise: objective units per 1/s above max_growth
    trajectory: Linear = DEFAULT_PATH  # the straight path the loop is linearised on
    draws: bool = STABILITY["draws"].default  # also every model-error draw of the training runs

    def describe(self) -> str:
        what = "nominal model" + (" and each training draw" if self.draws else "")
        if self.action == "report":
            return f"slowest mode of the linearised loop reported ({what})"
        cost = (
            "costs the divergence penalty"
            if self.action == "reject"
            else f"adds {self.penalty_weight:g} per 1/s above it to the objective"
        )
        return f"a slowest mode ({what}) growing faster than {self.max_growth:g} 1/s {cost}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "max_growth": self.max_growth,
            "action": self.action,
            "penalty_weight": self.penalty_weight,
            "trajectory": {"start": list(self.trajectory.start), "velocity": list(self.trajectory.velocity)},
            "draws": self.draws,
        }


def guard_from_config(cfg: Any, where: str) -> StabilityGuard:
    """The tuning file's ``stability`` block (absent: report only)."""
    return guard_from_values(STABILITY.validate(cfg, where))


def guard_from_values(v: Mapping[str, Any] | None) -> StabilityGuard:
    """The guard of a block STABILITY has validated (None: the block absent, report only)."""
    if v is None:
        return StabilityGuard()
    return StabilityGuard(
        max_growth=v["max_growth"],
        action=v["action"],
        penalty_weight=v["penalty_weight"],
        trajectory=v["trajectory"] or DEFAULT_PATH,
        draws=v["draws"],
    )


@dataclass(frozen=True)
class CaseMode:
    """The slowest mode of one analysed case (the nominal model, or one training run's plant)."""

    case: str  # "nominal" | "run <i>"
    growth: float  # Re(lambda) of the slowest mode, 1/s (inf: no operating point)
    period: float | None = None  # s (None: a real mode)
    label: str | None = None  # surge, sway, yaw, ...
    states: tuple[str, ...] = ()
    error: str | None = None  # why there is no operating point

    def as_dict(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "growth_per_s": self.growth if math.isfinite(self.growth) else None,
            "period_s": self.period,
            "label": self.label,
            "states": list(self.states),
            "error": self.error,
        }


def _slowest(case: str, sc: Scenario) -> CaseMode:
    try:
        m = analyze(sc).slowest
    except AnalysisError as exc:
        return CaseMode(case, math.inf, error=str(exc))
    return CaseMode(case, m.growth, m.period if m.pair else None, m.label, tuple(m.states))


def trial_modes(runs: RunSet, controller: Mapping[str, Any], guard: StabilityGuard) -> list[CaseMode]:
    """The slowest mode of the nominal model and (``guard.draws``) of each distinct plant of the runs."""
    from iqv_controller.factory import controller_spec  # the block validated once, as the objective does

    try:
        spec = controller_spec(controller, f"{runs.name}: controller")
    except ValueError as exc:
        return [CaseMode("nominal", math.inf, error=str(exc))]
    first = runs.scenario(0, spec)
    out = [_slowest("nominal", straight_path_variant(first, guard.trajectory, nominal=True))]
    if guard.draws:
        seen = {repr(first.design_vessel)}
        for i in range(len(runs.scenarios)):
            sc = runs.scenario(i, spec)
            key = repr(sc.vessel)
            if key in seen:
                continue  # the same plant (paired runs, or no plant error): the same linearised loop
            seen.add(key)
            out.append(_slowest(f"run {i}", straight_path_variant(sc, guard.trajectory)))
    return out


def worst(modes: Sequence[CaseMode]) -> CaseMode:
    """The case with the largest growth rate."""
    return max(modes, key=lambda m: m.growth)


def guarded_value(value: float, modes: Sequence[CaseMode], guard: StabilityGuard, penalty: float) -> float:
    """The trial's objective after the guard (``penalty``: the divergence penalty)."""
    growth = worst(modes).growth
    if guard.action == "report" or growth <= guard.max_growth:
        return value
    if guard.action == "reject" or not math.isfinite(growth):
        return max(value, penalty)
    return value + guard.penalty_weight * (growth - guard.max_growth)
