"""The documented gain bounds (``iqv_controller.bounds``) for a tuning's gain sets, and their report lines."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from iqv_metrics.offline.gain_bounds import scenario_bound_warnings
from iqv_metrics.tuning.spec import RunSet, TuningSpec


def tuning_bound_warnings(spec: TuningSpec, runs: RunSet, gains: Mapping[str, float]) -> list[str]:
    """The bounds a gain set breaks on the training campaign's first run (its vessel file, control period and
    measurement latency)."""
    return scenario_bound_warnings(runs.scenarios[0], spec.controller_block(dict(gains)))


def bound_lines(summary: Mapping[str, Any], baseline_name: str) -> list[str]:
    """The report's section on the documented bounds (summary["bound_warnings"]: {"tuned": [...], "paper": [...]})."""
    found: Mapping[str, Sequence[str]] | None = summary.get("bound_warnings")
    if found is None:
        return []
    lines = ["## The documented bounds (docs/tuning.md)", ""]
    for key, label in (("tuned", "tuned gains"), ("paper", baseline_name)):
        items = found.get(key) or []
        lines.append(f"- {label}: " + ("within every bound." if not items else f"{len(items)} broken:"))
        lines += [f"  - {text}" for text in items]
    return [*lines, ""]
