"""Scenario files: one experiment, fully specified (keys in docs/configuration.md, the SCENARIO block).

A scenario names the vessel (a file plus optional per-parameter overrides),
the controller (type, W, gains, options), the trajectory, the start pose,
the body-frame disturbance, the ocean current, the time step, the duration
and the plant/controller coupling. Unknown keys are errors; every accepted
key is honoured by the engine and by the node set.

``vessel.plant_scale`` ({parameter: factor}) changes the simulated plant only:
the controller's nominal model stays (1 - W) times the vessel file (with its
overrides), so a campaign can perturb the plant independently of W.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from iqv_controller.factory import (
    CONTROLLER_OPTIONS,
    Controller,
    ControllerSpec,
    build_controller,
    controller_spec,
    gains_from_file,
)
from iqv_trajectory.trajectories import Trajectory, trajectory_from_config
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.current import OceanCurrent, current_from_config
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.sim.disturbances import BodyDisturbance, disturbance_from_config
from iqv_vessel_sim.sim.sensors import SENSORS, SensorSpec, control_steps, sensor_spec
from iqv_vessel_sim.sim.settings import ACTUATORS, SIMULATION
from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS, AllocatorWeights, ThrustAllocator
from iqv_vessel_sim.validation import copy_plain, load_yaml_mapping, parse_yaml
from iqv_vessel_sim.vessel_setup import vessel_setup

COUPLINGS = ("sampled", "continuous")

#: Most time steps n = round(duration / dt) a scenario may ask for (e.g. 10,000 s at dt = 0.01 s).
MAX_STEPS = 1_000_000


def _label(value: Any, where: str) -> Any:
    return value  # any value; the run's name is str(value)


def _mapping_or_name(value: Any, where: str) -> Any:
    if not isinstance(value, (str, Mapping)):
        raise ValueError(f"{where}: expected a mapping with file (and optional overrides, damping_model)")
    return value


def _mapping(what: str, required: bool) -> Any:
    def check(value: Any, where: str) -> Any:
        if (required or value is not None) and not isinstance(value, Mapping):
            raise ValueError(f"{where}: expected a mapping with {what}")
        return value

    return check


def _block_ref(name: str, meaning: str, what: str, required: bool = False) -> Field:
    """A nested block whose keys its own loader checks (tables in docs/configuration.md)."""
    return Field(
        name,
        None,
        "",
        meaning,
        kind="custom",
        check=_mapping(what, required),
        allowed=f"mapping (`{name}`)",
        required=required,
    )


#: The ``metrics`` block: how the engine, the kernel and the node set average the indices
#: (iqv_metrics.evaluation.metrics.METRIC_MEANS; docs/interpretation.md, addendum of 2026-12-20).
METRICS = Block(
    "metrics",
    (
        Field(
            "mean",
            "trapezoid",
            "",
            "trapezoid: each index a trapezoid over time / (t_f - t_0) (the pinned reading); sample: the plain "
            "mean over the logged samples, as the paper's K_m = mean(KE) suggests (paper-compatibility).",
            kind="choice",
            choices=("trapezoid", "sample"),
        ),
        Field(
            "after",
            0.0,
            "s",
            "The indices from this time on (the start from rest skipped, as the docs' 'RMS after 20 s'); "
            "0: the whole run. Must leave at least two samples.",
            minimum=0.0,
            maximum=1.0e9,
        ),
    ),
)

#: The top-level keys of a scenario file. The nested blocks (vessel, controller, trajectory, disturbance,
#: current) are validated by their own loaders; dt, integrator, plant_saturation, start_pose and
#: start_velocity are the simulator node's fields (SIMULATION).
SCENARIO = Block(
    "scenario",
    (
        Field(
            "name",
            "scenario",
            "",
            "Label of the run (recordings, reports).",
            kind="custom",
            check=_label,
            allowed="text",
        ),
        Field("description", None, "", "Free text.", kind="custom", check=_label, allowed="text"),
        Field(
            "vessel",
            None,
            "",
            "The vessel: a file name, or a mapping with file and optional overrides, damping_model, plant_scale.",
            kind="custom",
            check=_mapping_or_name,
            allowed="file name \\| mapping (`vessel`)",
            required=True,
        ),
        _block_ref(
            "controller",
            "The controller: type, W, gains (a mapping or a gains file) and options.",
            "type, W and gains",
            True,
        ),
        _block_ref("trajectory", "The desired path: type and its parameters.", "a type", True),
        replace(SIMULATION["start_pose"], required=True),
        SIMULATION["start_velocity"],
        _block_ref("disturbance", "Body-frame disturbance f_E (absent: none).", "a type"),
        _block_ref("current", "Constant earth-frame ocean current (absent: none).", "V_x, V_y (m/s)"),
        replace(SIMULATION["dt"], required=True),
        SIMULATION["control_period"],
        Field(
            "duration",
            None,
            "s",
            "Run length T, at least dt; samples k = 0..round(T/dt), at most 1,000,000 steps.",
            minimum=0.0,
            exclusive_minimum=True,
            required=True,
        ),
        Field(
            "coupling",
            "sampled",
            "",
            "sampled: a digital controller, tau_k held over each step (what the node set does); continuous: "
            "plant and controller integrated together (the paper's Simulink semantics).",
            kind="choice",
            choices=COUPLINGS,
        ),
        SIMULATION["integrator"],
        SIMULATION["plant_saturation"],
        Field(
            "plant_thrusters",
            False,
            "",
            "Run the wrench through the vessel file's thrusters (allocation with these weights, and each "
            "thruster's lag); true: weights 1. Needs a thrusters layout; continuous coupling: dt <= every "
            "time_constant.",
            kind="block",
            block=ALLOCATOR_WEIGHTS,
            switch=True,
        ),
        Field(
            "sensors",
            None,
            "",
            "What the controller measures: noise, drift, latency, dropped samples (absent: the true state at "
            "once). Needs coupling: sampled.",
            kind="block",
            block=SENSORS,
        ),
        Field(
            "actuators",
            None,
            "",
            "The wrench's dead zone (absent: none).",
            kind="block",
            block=ACTUATORS,
        ),
        Field(
            "metrics",
            None,
            "",
            "How the indices of eq. (68) are computed (absent: trapezoid means).",
            kind="block",
            block=METRICS,
        ),
    ),
)
TOP_KEYS_REQUIRED = SCENARIO.required
TOP_KEYS_OPTIONAL = tuple(k for k in SCENARIO.names if k not in SCENARIO.required)


@dataclass(frozen=True)
class Scenario:
    name: str
    raw: dict[str, Any]  # the validated mapping (with defaults filled), the manifest
    vessel: VesselParams  # true plant parameters
    controller: ControllerSpec  # the controller block, validated once
    controller_cfg: dict[str, Any]  # the same block as a mapping (the manifest's)
    trajectory: Trajectory
    start_pose: tuple[float, float, float]  # x (m), y (m), psi (rad), NED
    start_velocity: tuple[float, float, float]  # u, v (m/s), r (rad/s)
    disturbance: BodyDisturbance
    current: OceanCurrent
    dt: float  # s
    duration: float  # s
    coupling: str
    integrator: str
    plant_saturation: bool
    model_vessel: VesselParams | None = None  # the controller's basis before W (None: the plant)
    #: run the wrench through the vessel's thrusters (allocation with these weights, lag); None: off
    plant_thrusters: AllocatorWeights | None = None
    metrics_mean: str = "trapezoid"  # the ``metrics.mean`` key: trapezoid or sample
    metrics_after: float = 0.0  # s, the ``metrics.after`` key: the indices from this time on
    #: what the controller measures (iqv_vessel_sim.sim.sensors); None: the true state, at once
    sensors: SensorSpec | None = None
    control_steps: int = 1  # m: the controller samples every m plant steps (control_period / dt)
    deadband: tuple[float, float] = (0.0, 0.0)  # the wrench's dead zone (N, N m), the ``actuators`` block
    thruster_deadband: float = 0.0  # N, each thruster's dead zone (plant_thrusters)

    @property
    def control_period(self) -> float:
        """The controller's sample period m dt (s)."""
        return self.control_steps * self.dt

    @property
    def design_vessel(self) -> VesselParams:
        """The vessel the controller is designed for (the file; the plant without plant_scale)."""
        return self.model_vessel if self.model_vessel is not None else self.vessel

    @property
    def controller_type(self) -> str:
        """The control law: iqv or cl."""
        return self.controller.type

    @property
    def W(self) -> float:
        """The model uncertainty W of the controller block (1)."""
        return self.controller.W

    def make_controller(self) -> Controller:
        """A fresh controller for this scenario, built from the validated spec (no validation again)."""
        return build_controller(self.design_vessel, self.controller)

    @property
    def steps(self) -> int:
        """n = round(T/dt); samples k = 0..n (docs/interpretation.md, Metrics)."""
        return int(round(self.duration / self.dt))

    @property
    def nominal_vessel(self) -> VesselParams:
        """The controller's model: every inertia and damping parameter (1 - W) times the design vessel's."""
        return self.design_vessel.scaled(1.0 - self.W)


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """data['a']['b'] = value for 'a.b' (creating mappings on the way)."""
    parts = dotted.split(".")
    if not all(parts):
        raise ValueError(f"--set {dotted}: expected a dotted key such as controller.gains.k_x")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise ValueError(f"--set {dotted}: {part} is not a mapping")
        node = nxt
    node[parts[-1]] = value


def parse_set_option(item: str) -> tuple[str, Any]:
    """'a.b=value' -> ('a.b', YAML-parsed value)."""
    if "=" not in item:
        raise ValueError(f"--set {item}: expected dotted.key=value")
    key, text = item.split("=", 1)
    value = parse_yaml(text, f"--set {key}: value") if text.strip() else None
    return key.strip(), value


def _inline_gains_file(data: dict[str, Any], base_dir: Path | None, where: str) -> None:
    """controller.gains given as a file name (config/gains/*.yaml, iqv-tune's gains.yaml): its mapping instead."""
    ccfg = data.get("controller")
    if isinstance(ccfg, dict) and isinstance(ccfg.get("gains"), str):
        ctype = CONTROLLER_OPTIONS["type"].validate(ccfg.get("type", "iqv"), f"{where}.controller.type")
        ccfg["gains"] = gains_from_file(ccfg["gains"], ctype, base_dir, f"{where}.controller.gains")


def load_scenario_dict(path: str | Path, sets: list[str] | None = None) -> tuple[dict[str, Any], Path]:
    p = resolve_config_file(path, "scenarios")
    data = load_yaml_mapping(p)
    _inline_gains_file(data, p.parent, str(path))  # so that --set controller.gains.k_x=... sets one gain
    for item in sets or []:
        key, value = parse_set_option(item)
        set_dotted(data, key, value)
    return data, p.parent


#: Disturbances already built, by their block's content (repr of the YAML data): a campaign builds
#: thousands of scenarios that share one disturbance, a frozen object whose build compiles its
#: expressions; an invalid block raises and nothing is kept.
_DISTURBANCES: dict[str, BodyDisturbance] = {}
_MEMO_ENTRIES = 1024


def _disturbance(cfg: Any, where: str) -> BodyDisturbance:
    key = repr(cfg)
    found = _DISTURBANCES.get(key)
    if found is None:
        found = disturbance_from_config(cfg, where)  # an invalid block raises: nothing kept
        if len(_DISTURBANCES) >= _MEMO_ENTRIES:
            _DISTURBANCES.clear()
        _DISTURBANCES[key] = found
    return found


def scenario_from_dict(
    data: Mapping[str, Any], base_dir: Path | None = None, where: str = "scenario", *, owned: bool = False
) -> Scenario:
    """The scenario of a mapping; ``owned``: the caller gives the mapping away (it becomes the manifest,
    ``raw``, with the defaults filled in), else it is copied first."""
    cfg: dict[str, Any] = data if owned and isinstance(data, dict) else copy_plain(dict(data))
    top = SCENARIO.validate(cfg, where)  # keys and the top-level values (cfg stays the manifest)

    vcfg = cfg["vessel"]
    if isinstance(vcfg, str):
        vcfg = {"file": vcfg}
    setup = vessel_setup(vcfg, base_dir, f"{where}.vessel")  # the one vessel pipeline (validated there)
    vcfg["damping_model"] = vcfg.get("damping_model", "full")
    vessel = setup.plant
    model_vessel = setup.design if setup.plant is not setup.design else None  # the controller keeps the design

    ccfg = cfg["controller"]
    if not isinstance(ccfg, dict):
        raise ValueError(f"{where}.controller: expected a mapping with type, W and gains")
    _inline_gains_file(cfg, base_dir, where)
    controller = controller_spec(ccfg, f"{where}.controller")  # the one validation of the block

    start_pose = top["start_pose"]
    current = current_from_config(cfg.get("current"), f"{where}.current")
    start_velocity = top["start_velocity"]
    if start_velocity == "water":
        # at rest relative to the water: nu(0) = R(psi0)^T [V_x, V_y, 0]
        start_velocity = (*current.in_body(start_pose[2]), 0.0)
    dt = top["dt"]
    duration = top["duration"]
    if duration < dt:
        raise ValueError(f"{where}.duration: expected at least one step (>= dt = {dt}), got {duration}")
    after = float((top["metrics"] or {}).get("after", 0.0))
    if after > duration - dt:
        raise ValueError(
            f"{where}.metrics.after: expected a time before the last step ({duration - dt:g} s), got {after:g} s"
        )
    steps = duration / dt
    if steps > MAX_STEPS:
        raise ValueError(
            f"{where}.dt: duration / dt = {duration:g} / {dt:g} = {steps:.4g} steps, more than the "
            f"{MAX_STEPS:,}-step limit; use a larger dt or a shorter duration"
        )
    coupling = top["coupling"]
    integrator = top["integrator"]

    plant_thrusters = plant_thrusters_from_config(
        top["plant_thrusters"], vessel, coupling, dt, f"{where}.plant_thrusters"
    )
    if plant_thrusters is not None:
        cfg["plant_thrusters"] = plant_thrusters.to_dict()  # the manifest records the weights

    scenario = Scenario(
        name=str(top["name"]),
        raw={},
        vessel=vessel,
        controller=controller,
        controller_cfg=ccfg,
        trajectory=trajectory_from_config(cfg["trajectory"], f"{where}.trajectory"),
        start_pose=start_pose,
        start_velocity=start_velocity,
        disturbance=_disturbance(cfg.get("disturbance"), f"{where}.disturbance"),
        current=current,
        dt=dt,
        duration=duration,
        coupling=coupling,
        integrator=integrator,
        plant_saturation=top["plant_saturation"],
        model_vessel=model_vessel,
        plant_thrusters=plant_thrusters,
        metrics_mean=(top["metrics"] or {}).get("mean", "trapezoid"),
        metrics_after=float((top["metrics"] or {}).get("after", 0.0)),
        **_loop_imperfections(top, cfg, coupling, dt, where),
    )
    _check_controller(scenario)  # what depends on the vessel too (CL: hand point off the pivot) is refused now
    if controller.type == "iqv":
        ccfg.setdefault("error_rotation", "heading")  # the manifest records the rotation of (17)-(18)
    cfg.setdefault("coupling", coupling)
    cfg.setdefault("integrator", integrator)
    object.__setattr__(scenario, "raw", cfg)
    return scenario


#: (design vessel, controller spec) pairs whose controller was built: a campaign's runs share both (the
#: plant varies, the design is the vessel file's one object), and a build is a function of the two
#: (frozen, compared by value); a pair that raises is not kept, so it raises again.
_BUILT: set[tuple[VesselParams, ControllerSpec]] = set()


def _check_controller(scenario: Scenario) -> None:
    """The scenario's controller built once to refuse it now rather than at the run (each pair once)."""
    key = (scenario.design_vessel, scenario.controller)
    if key not in _BUILT:
        scenario.make_controller()
        if len(_BUILT) >= _MEMO_ENTRIES:
            _BUILT.clear()
        _BUILT.add(key)


def _loop_imperfections(top: Mapping[str, Any], cfg: dict[str, Any], coupling: str, dt: float, where: str) -> Any:
    """The ``sensors``, ``control_period`` and ``actuators`` keys (iqv_vessel_sim.sim.sensors): a sampled loop."""
    m = control_steps(top["control_period"], dt, f"{where}.control_period")
    sensors = sensor_spec(top["sensors"], dt, f"{where}.sensors")
    if coupling == "continuous" and (sensors is not None or m > 1):
        key = "sensors" if sensors is not None else "control_period"
        raise ValueError(f"{where}.{key}: needs coupling: sampled (a digital controller samples a measurement)")
    steps = int(round(top["duration"] / dt))
    if steps % m:
        raise ValueError(
            f"{where}.duration: expected a whole number of control periods ({m * dt:g} s), got {top['duration']:g} s"
        )
    if sensors is not None:
        cfg["sensors"] = sensors.to_dict()  # the manifest records every field
    act = top["actuators"] or {}
    if act.get("thruster_deadband", 0.0) > 0.0 and top["plant_thrusters"] in (False, None):
        raise ValueError(f"{where}.actuators.thruster_deadband: needs plant_thrusters (the thrusters' commands)")
    return {
        "sensors": sensors,
        "control_steps": m,
        "deadband": (act.get("deadband_tau_u", 0.0), act.get("deadband_tau_r", 0.0)),
        "thruster_deadband": act.get("thruster_deadband", 0.0),
    }


def plant_thrusters_from_config(
    value: Any, vessel: VesselParams, coupling: str, dt: float, where: str
) -> AllocatorWeights | None:
    """The ``plant_thrusters`` key: false (default), true, or {yaw_weight, sway_weight} of the allocation.

    Needs a vessel file with a thruster layout that can give surge and yaw. The
    continuous coupling integrates the thrusters' lag with the explicit Runge-Kutta
    step of the hull, which needs dt <= every non-zero time constant (the sampled
    coupling solves the lag exactly and has no such limit).
    """
    if value is False or value is None:
        return None
    weights = AllocatorWeights() if value is True else AllocatorWeights(**ALLOCATOR_WEIGHTS.validate(value, where))
    if not vessel.thrusters:
        raise ValueError(
            f"{where}: the vessel file ({vessel.name}) has no thruster layout "
            "(docs/real-vessel.md, The thruster layout in a vessel file)"
        )
    try:
        ThrustAllocator(vessel.thrusters, weights.yaw_weight, weights.sway_weight)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if coupling == "continuous":
        for t in vessel.thrusters:
            if 0.0 < t.time_constant < dt:
                raise ValueError(
                    f"{where}: the continuous coupling integrates the thruster lag with the hull's explicit "
                    f"Runge-Kutta step, which needs dt <= each time_constant; thruster {t.name!r} has "
                    f"{t.time_constant:g} s < dt = {dt:g} s. Use coupling: sampled (the lag solved exactly) "
                    "or a smaller dt"
                )
    return weights


def load_scenario(path: str | Path, sets: list[str] | None = None) -> Scenario:
    data, base = load_scenario_dict(path, sets)
    return scenario_from_dict(data, base, where=str(path))
