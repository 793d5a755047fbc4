"""The one vessel pipeline (iqv_vessel_sim.vessel_setup): file -> overrides -> damping model -> plant factors.

Checked against the steps done by hand with the model's own operations (load_vessel, with_overrides,
without_nonlinear_damping), and against what a scenario and the node set build from the same block.
"""

from __future__ import annotations

import pytest

from iqv_metrics.nodeset.parameters import node_parameters
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.model import load_vessel
from iqv_vessel_sim.validation import parse_yaml
from iqv_vessel_sim.vessel_setup import vessel_setup

KAMBARA = config_dir() / "vessels" / "kambara.yaml"


def test_a_file_name_alone_is_the_file():
    setup = vessel_setup("kambara.yaml")
    assert setup.path.resolve() == KAMBARA.resolve()
    assert setup.design == load_vessel(KAMBARA) and setup.plant is setup.design


def test_overrides_then_damping_model_then_plant_factors():
    file = load_vessel(KAMBARA)
    cfg = {
        "file": "kambara.yaml",
        "overrides": {"m11": 200.0, "tau_u_max": 300.0},
        "damping_model": "linear",
        "plant_scale": {"m11": 1.25, "N_r": 0.5, "X_abs_u_u": 2.0},
    }
    setup = vessel_setup(cfg)
    by_hand = file.with_overrides({"m11": 200.0, "tau_u_max": 300.0}).without_nonlinear_damping()
    assert setup.design == by_hand
    assert setup.plant.m11 == 200.0 * 1.25 and setup.plant.N_r == file.N_r * 0.5
    assert setup.plant.X_abs_u_u == 0.0  # zeroed by the damping model before the factor
    assert setup.plant.m22 == file.m22 and setup.plant.limits.tau_u_max == 300.0  # limits kept


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"file": "kambara.yaml", "plant_scale": {"m99": 1.1}}, r"^vessel\.plant_scale\.m99: unknown vessel parameter"),
        ({"file": "kambara.yaml", "plant_scale": {"m11": 0.0}}, r"^vessel\.plant_scale\.m11: expected a number > 0"),
        ({"file": "kambara.yaml", "damping_model": "cubic"}, r"^vessel\.damping_model: expected one of full, linear"),
        ({"file": "kambara.yaml", "overrides": {"m11": -1.0}}, r"kambara\.yaml overrides\.m11: expected a number > 0"),
        ({"file": "kambara.yaml", "colour": "red"}, r"^vessel\.colour: unknown key"),
        ({"file": "no_such_boat.yaml"}, r"no_such_boat\.yaml: vessels file not found"),
        (
            {"file": "kambara.yaml", "plant_scale": {"m23": 1e6}},
            r"^vessel\.plant_scale\.m23: M must be positive definite",
        ),
    ],
)
def test_errors_name_the_field(cfg, message):
    with pytest.raises(ValueError, match=message):
        vessel_setup(cfg)


def test_the_scenario_and_the_simulator_parameters_describe_one_vessel():
    """The scenario's plant and design, and the simulator's parameters (the design's file and overrides
    plus the factors) rebuilt through the pipeline, are the same vessels, float for float."""
    sets = ["vessel={file: kambara.yaml, overrides: {m22: 250.0}, plant_scale: {m11: 1.3, N_r: 0.8}}"]
    sc = load_scenario("kambara_cycloid_var.yaml", sets)
    sim = node_parameters(sc)["sim"]
    factors = {k.split(".", 1)[1]: v for k, v in sim.items() if k.startswith("plant_scale.")}
    setup = vessel_setup(
        {
            "file": sim["vessel_file"],
            "overrides": parse_yaml(sim["vessel_overrides"], "vessel_overrides"),
            "damping_model": sim["damping_model"],
            "plant_scale": factors,
        }
    )
    assert setup.plant == sc.vessel and factors == {"m11": 1.3, "N_r": 0.8}
    assert setup.design == sc.design_vessel  # the controller's basis: no plant factors
    assert setup.design.m22 == 250.0 and setup.design.m11 == load_vessel(KAMBARA).m11
