"""Per-thruster forces of a recorded run, for the limit report against the vessel's real envelope.

Sources, first found wins:

1. ``topics``: the allocator's per-thruster command topics (``thrusters/<name>/cmd``,
   std_msgs/Float64, N; thrust_allocator_node publishes them to the driver and
   recorder_node records them with ``all_topics``, as ``iqv-experiment --no-sim``
   sets). Float64 carries no stamp: each force holds from its receive (log) time
   until the next message on its topic.
2. ``reallocated``: a simulator run with ``plant_thrusters`` (the manifest says so,
   with the allocator's weights). The simulator's allocation is deterministic, so
   the commanded wrench of ``controller/internals`` (tau_u, tau_r; clipped to the
   box first when ``plant_saturation`` was on, as the simulator does) allocated
   again gives the forces the simulator commanded, at the sample stamps. Checked
   against the recorded ``wrench_applied`` (the achieved wrench): a mismatch is
   reported as a warning.

Without either (a vessel with thrusters whose run used neither), there is no
per-thruster report.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.bag.reader import Recording
from iqv_metrics.evaluation.metrics import ThrusterLimitEntry, thruster_report
from iqv_vessel_sim.model import VesselParams, clamp_wrench
from iqv_vessel_sim.thrusters import ThrustAllocator, weights_from_config

FloatArray = NDArray[np.float64]

#: The allocator's default per-thruster command topic (thrust_allocator_node's ``thruster_topic``).
THRUSTER_TOPIC = "thrusters/{name}/cmd"
#: Relative tolerance of the re-allocated achieved wrench against the recorded wrench_applied.
APPLIED_TOL = 1e-6


@dataclass
class ThrusterUse:
    entries: list[ThrusterLimitEntry]
    source: str  # "topics" or "reallocated"
    warnings: list[str] = field(default_factory=list)


def _from_topics(rec: Recording, vessel: VesselParams) -> dict[str, tuple[FloatArray, FloatArray]] | None:
    found = {t.name: rec.find_topic(THRUSTER_TOPIC.format(name=t.name)) for t in vessel.thrusters}
    if not all(found.values()):
        return None
    out = {}
    for name, topic in found.items():
        assert topic is not None
        pairs = [(raw.log_time, float(msg.data)) for raw, msg in rec.decoded(topic)]
        pairs.sort(key=lambda p: p[0])
        # from the first message, in integer ns first: wall-clock ns as float seconds lose ~0.2 us
        first = pairs[0][0] if pairs else 0
        out[name] = (np.array([p[0] - first for p in pairs], dtype=float) * 1e-9, np.array([p[1] for p in pairs]))
    return out


def _plant_thrusters(manifest: Mapping[str, Any] | None) -> Any:
    if not manifest:
        return None
    value = manifest.get("plant_thrusters")
    if value is None:
        value = (manifest.get("scenario_config") or {}).get("plant_thrusters")
    return value if value not in (None, False) else None


def recorded_thruster_use(
    rec: Recording, series: Mapping[str, FloatArray], manifest: Mapping[str, Any] | None, vessel: VesselParams
) -> ThrusterUse | None:
    """The per-thruster report of a recording (module doc), or None without a source."""
    if not vessel.thrusters:
        return None
    topics = _from_topics(rec, vessel)
    if topics is not None:
        entries = [
            e
            for th in vessel.thrusters
            for e in thruster_report(topics[th.name][0], {th.name: topics[th.name][1]}, [th])
        ]
        return ThrusterUse(entries, "topics")
    cfg = _plant_thrusters(manifest)
    if cfg is None or "tau_u" not in series or "tau_r" not in series:
        return None
    weights = weights_from_config({} if cfg is True else dict(cfg), "manifest.plant_thrusters")
    allocator = ThrustAllocator(vessel.thrusters, weights.yaw_weight, weights.sway_weight)
    box = bool(manifest.get("plant_saturation", False)) if manifest else False
    lim = vessel.limits
    n = len(series["t"])
    forces = np.zeros((n, len(vessel.thrusters)))
    achieved = np.zeros((n, 2))
    for k, (tu, tr) in enumerate(zip(series["tau_u"], series["tau_r"], strict=True)):
        if box:
            tu, tr = clamp_wrench(float(tu), float(tr), lim.tau_u_max, lim.tau_r_max)
        a = allocator.allocate(float(tu), float(tr), 0.0)
        forces[k] = a.forces
        achieved[k] = (a.achieved[0], a.achieved[2])
    warnings = []
    if "tau_u_applied" in series and "tau_r_applied" in series:
        recorded = np.column_stack([series["tau_u_applied"], series["tau_r_applied"]])
        err = np.abs(recorded - achieved) / np.maximum(1.0, np.abs(achieved))
        if len(err) and float(np.max(err)) > APPLIED_TOL:
            k = int(np.argmax(np.max(err, axis=1)))
            warnings.append(
                f"wrench_applied differs from the re-allocated command at t = {series['t'][k]:.6g} s "
                f"(recorded ({recorded[k, 0]:.6g} N, {recorded[k, 1]:.6g} N m), allocated ({achieved[k, 0]:.6g} N, "
                f"{achieved[k, 1]:.6g} N m)): the per-thruster report may not be what the simulator applied"
            )
    names = [t.name for t in vessel.thrusters]
    entries = thruster_report(series["t"], {name: forces[:, i] for i, name in enumerate(names)}, vessel.thrusters)
    return ThrusterUse(entries, "reallocated", warnings)
