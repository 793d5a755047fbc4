"""The offline engine against the independent reference values and a second implementation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario, load_scenario_dict, scenario_from_dict

from oracle import run_oracle

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"

#: An independent implementation's figures for the 8 paper scenarios in both couplings
#: (keys coupling/vehicle/trajectory/disturbance; docs/interpretation.md is what it implements).
REFERENCE_VALUES = Path(__file__).resolve().parents[1] / "data" / "reference_values.json"

PAPER_CELLS = [
    (coupling, vessel, traj, dist)
    for coupling in ("sampled", "continuous")
    for vessel in ("sirene", "kambara")
    for traj in ("linear", "cycloid")
    for dist in ("const", "var")
]


def test_reference_values_cover_every_paper_cell() -> None:
    assert sorted(json.loads(REFERENCE_VALUES.read_text())) == sorted("/".join(c) for c in PAPER_CELLS)


@pytest.mark.parametrize("coupling,vessel,traj,dist", PAPER_CELLS)
def test_paper_scenarios_match_reference_values(coupling: str, vessel: str, traj: str, dist: str) -> None:
    reference = json.loads(REFERENCE_VALUES.read_text())[f"{coupling}/{vessel}/{traj}/{dist}"]
    result = run(load_scenario(SCENARIOS / f"{vessel}_{traj}_{dist}.yaml", [f"coupling={coupling}"]))
    assert result.ok
    for key, expected in reference.items():
        assert result.metrics[key] == pytest.approx(expected, rel=1e-5), key


# Scenarios that are not shipped: every accepted field must be honoured.
VARIANTS = [
    ("kambara_linear_const", ["start_pose=[-3.0, 4.0, 0.3]", "duration=40"]),
    ("kambara_cycloid_var", ["controller.W=0.1", "duration=40"]),
    (
        "kambara_cycloid_const",
        ["controller.gains.k_x=15", "controller.gains.k_psi=2.0", "controller.gains.beta_2=0.05", "duration=30"],
    ),
    ("sirene_linear_var", ["dt=0.02", "duration=30"]),
    ("sirene_cycloid_const", ["vessel.overrides={m23: -500.0, N_r: 1200.0, Y_abs_v_v: 500.0}", "duration=30"]),
    (
        "kambara_linear_var",
        ["coupling=continuous", "controller.gains.lambda_1=0.3", "controller.gains.Gamma_2=0.3", "duration=30"],
    ),
    (
        "kambara_linear_const",
        ["disturbance={type: constant, f_u: -5.0, f_v: 3.0, f_r: -1.0}", "controller.gains.gamma=3.0", "duration=30"],
    ),
    (
        "sirene_cycloid_var",
        [
            "trajectory={type: cycloid, speed: 0.5, radius: 4.0, omega: 0.03, center: [1.0, 8.0]}",
            "duration=30",
            "coupling=continuous",
        ],
    ),
    (
        "kambara_linear_const",
        [
            "trajectory={type: linear, start: [1.0, -1.0], velocity: [0.3, -0.25]}",
            "start_velocity=[0.2, 0.0, 0.0]",
            "duration=30",
        ],
    ),
    ("kambara_cycloid_const", ["vessel.damping_model=linear", "disturbance={type: none}", "duration=30"]),
    # the paper-compatibility rotation of (17)-(18), in both couplings
    ("sirene_linear_var", ["controller.error_rotation=heading_degrees", "duration=40"]),
    ("kambara_linear_const", ["controller.error_rotation=heading_degrees", "coupling=continuous", "duration=40"]),
    (
        "kambara_cycloid_var",
        ["controller.error_rotation=heading_degrees", "start_pose=[-3.0, 9.0, 0.4]", "duration=30"],
    ),
]


@pytest.mark.parametrize("name,sets", VARIANTS, ids=[f"{n}:{'|'.join(s)}" for n, s in VARIANTS])
def test_unshipped_scenarios_agree_with_independent_implementation(name: str, sets: list[str]) -> None:
    data, base = load_scenario_dict(SCENARIOS / f"{name}.yaml", sets)
    result = run(scenario_from_dict(data, base))
    assert result.ok
    expected = run_oracle(data)
    for key, value in expected.items():
        assert result.metrics[key] == pytest.approx(value, rel=1e-5, abs=1e-12), key


def test_set_overrides_change_the_run() -> None:
    """A --set that is accepted must change the outcome (no silently ignored field)."""
    base = run(load_scenario(SCENARIOS / "kambara_linear_const.yaml", ["duration=20"]))
    other = run(load_scenario(SCENARIOS / "kambara_linear_const.yaml", ["duration=20", "controller.gains.k_x=10"]))
    assert base.metrics["MIA_xe"] != other.metrics["MIA_xe"]


def test_sample_count_and_end_time() -> None:
    result = run(load_scenario(SCENARIOS / "kambara_linear_const.yaml"))
    t = result.series["t"]
    assert len(t) == 6668  # n = round(200/0.03) = 6667, k = 0..n
    assert t[-1] == pytest.approx(200.01)
    assert t[1234] == 1234 * 0.03  # from k, not accumulated


def test_initial_sliding_surfaces_are_zero() -> None:
    result = run(load_scenario(SCENARIOS / "sirene_linear_const.yaml", ["duration=1", "coupling=continuous"]))
    assert result.series["S1"][0] == pytest.approx(0.0, abs=1e-12)
    assert result.series["S2"][0] == pytest.approx(0.0, abs=1e-12)


def test_diverging_run_is_reported_not_crashed() -> None:
    # SIRENE on the linear path from (2, -3, -0.5) diverges in every coupling (docs/interpretation.md).
    result = run(load_scenario(SCENARIOS / "sirene_linear_const.yaml", ["start_pose=[2.0, -3.0, -0.5]"]))
    assert not result.ok
    assert result.diverged_at is not None and 0.0 < result.diverged_at < 200.01
    assert result.metrics == {}
    assert all(math.isfinite(x) for x in result.series["x"])


def test_plant_saturation_limits_applied_wrench() -> None:
    result = run(load_scenario(SCENARIOS / "kambara_linear_const.yaml", ["duration=10", "plant_saturation=true"]))
    assert max(abs(result.series["tau_u_applied"])) <= 140.0
    assert max(abs(result.series["tau_r_applied"])) <= 8.0
    assert max(abs(result.series["tau_u"])) > 140.0  # the command itself is not clipped


def test_anti_windup_controller_never_commands_beyond_limits() -> None:
    result = run(
        load_scenario(
            SCENARIOS / "kambara_linear_const.yaml",
            ["duration=20", "plant_saturation=true", "controller.anti_windup=true"],
        )
    )
    assert max(abs(result.series["tau_u"])) <= 140.0
    assert max(abs(result.series["tau_r"])) <= 8.0
    # frozen integrators while saturated: f_u_hat stays 0 during the first (saturated) samples
    assert result.series["f_u_hat"][1] == 0.0


@pytest.mark.parametrize(
    "sets,match",
    [
        (["controller.gains.k_x=-1"], r"controller\.gains\.k_x: expected a number > 0"),
        (["controller.gains.kx=1"], r"controller\.gains\.kx: unknown key"),
        (["dt=0"], r"\.dt: expected a number >= 1e-06"),
        (["coupling=simulink"], r"\.coupling: expected one of sampled, continuous"),
        (["trajectory.type=spiral"], r"trajectory\.type: expected one of"),
        (["start_pose=[1, 2]"], r"start_pose: expected a list of 3 numbers"),
        (["vessel.overrides={m22: 10.0}"], r"m23: M must be positive definite"),
        (["vessel.overrides={Q_x: 1.0}"], r"Q_x: unknown vessel parameter"),
        (["bogus=1"], r"bogus: unknown key"),
        (["disturbance.type=gusts"], r"disturbance\.type: expected one of none, constant, sinusoids"),
        (["controller.W=1.5"], r"controller\.W: expected a number <= 0\.95"),
        (
            ["controller.error_rotation=degrees"],
            r"controller\.error_rotation: expected one of heading, heading_degrees",
        ),
    ],
)
def test_bad_scenarios_raise_value_errors_naming_the_field(sets: list[str], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_scenario(SCENARIOS / "kambara_linear_const.yaml", sets)


def test_every_shipped_scenario_loads() -> None:
    files = sorted(SCENARIOS.glob("*.yaml"))
    assert len(files) >= 8
    for f in files:
        load_scenario(f)


def test_error_rotation_is_refused_for_the_cl_controller() -> None:
    """The CL law does not use (17)-(18): the option would only relabel its x_e, y_e."""
    with pytest.raises(ValueError, match=r"controller\.error_rotation: applies to the IQV controller only"):
        load_scenario(SCENARIOS / "cl_kambara_linear_current.yaml", ["controller.error_rotation=heading_degrees"])
    assert "error_rotation" not in load_scenario(SCENARIOS / "cl_kambara_linear_current.yaml").raw["controller"]


def test_manifest_and_node_parameters_carry_the_error_rotation() -> None:
    """The scenario's mapping (the manifest) records the rotation, default included; the node set gets it."""
    from iqv_metrics.bag.reader import build_manifest
    from iqv_metrics.nodeset.parameters import node_parameters

    default = load_scenario(SCENARIOS / "kambara_linear_const.yaml")
    assert build_manifest(default)["controller"]["error_rotation"] == "heading"
    assert node_parameters(default)["controller"]["error_rotation"] == "heading"
    degrees = load_scenario(SCENARIOS / "kambara_linear_const.yaml", ["controller.error_rotation=heading_degrees"])
    assert build_manifest(degrees)["controller"]["error_rotation"] == "heading_degrees"
    assert node_parameters(degrees)["controller"]["error_rotation"] == "heading_degrees"
    # a manifest's scenario mapping loads again as the same run
    again = scenario_from_dict(build_manifest(degrees)["scenario_config"], SCENARIOS)
    assert again.controller_cfg["error_rotation"] == "heading_degrees"
