"""The one vessel pipeline (iqv_vessel_sim.vessel_setup): file -> overrides -> damping model -> plant factors.

Checked against the steps done by hand with the model's own operations (load_vessel, with_overrides,
without_nonlinear_damping), and against what a scenario and the node set build from the same block.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from iqv_metrics.nodeset.parameters import node_parameters
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.model import VesselParams, load_vessel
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


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"file": "kambara.yaml", "plant_scale": {"m11": 1e308}}, r"^vessel\.plant_scale\.m11: expected a finite"),
        (  # 0.1 kg times the smallest double rounds to 0: m11 must stay > 0
            {"file": "kambara.yaml", "overrides": {"m11": 0.1}, "plant_scale": {"m11": 5e-324}},
            r"^vessel\.plant_scale\.m11: expected a number > 0",
        ),
    ],
)
def test_a_factor_whose_product_breaks_the_files_rule_is_refused(cfg: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        vessel_setup(cfg)


def test_the_factors_scale_the_design_and_keep_the_rest() -> None:
    """Only the scaled parameters change (the products exactly); a damping term of 0 stays 0 under a
    factor; the limits and the thruster layout are the design's own."""
    setup = vessel_setup(
        {"file": "catamaran_usv.yaml", "damping_model": "linear", "plant_scale": {"m23": 0.5, "N_abs_r_r": 3.0}}
    )
    design, plant = setup.design, setup.plant
    assert plant.m23 == design.m23 * 0.5 and plant.N_abs_r_r == 0.0 == design.N_abs_r_r
    assert plant.limits is design.limits and plant.thrusters is design.thrusters and plant.thrusters
    assert plant.to_dict() == {**design.to_dict(), "m23": design.m23 * 0.5}
    assert plant.packed == tuple(plant.to_dict()[k] for k in plant.packed._fields)


def _rewrite(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert len(old) == len(new) and text.count(old) == 1  # the same size: only the times tell the edit
    path.write_text(text.replace(old, new), encoding="utf-8")


def test_an_edited_vessel_file_is_read_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A file is read once while its stat stands; an edit is seen, however recent: a file modified within
    SETTLE_SECONDS of its read is read on every call, an older one when its stat changes (here the size and
    mtime are put back, the ctime still tells)."""
    import os

    from iqv_vessel_sim import vessel_setup as module

    reads: list[str] = []
    original = module.load_vessel

    def counting(path: Path, overrides: Any = None) -> VesselParams:
        reads.append(str(path))
        return original(path, overrides)

    monkeypatch.setattr(module, "load_vessel", counting)
    path = tmp_path / "boat.yaml"
    path.write_text(KAMBARA.read_text(encoding="utf-8"), encoding="utf-8")
    assert load_vessel(KAMBARA).m11 == 175.4

    # just written: read on every call, so an edit within the clock's tick is seen
    assert vessel_setup(str(path)).design.m11 == 175.4
    _rewrite(path, "m11: 175.4", "m11: 176.5")
    assert vessel_setup(str(path)).design.m11 == 176.5 and len(reads) == 2

    # settled (modified an hour ago): one read, then the stat alone
    hour_ago = os.stat(path).st_mtime_ns - 3600 * 10**9
    os.utime(path, ns=(hour_ago, hour_ago))
    later = module.time.time_ns() + 60 * 10**9  # the clock of the reads: a minute on, the file long settled
    monkeypatch.setattr(module.time, "time_ns", lambda: later)
    for _ in range(3):
        assert vessel_setup({"file": str(path), "plant_scale": {"m11": 2.0}}).plant.m11 == 2.0 * 176.5
    assert len(reads) == 3, "a settled file was read again with its stat unchanged"
    _rewrite(path, "m11: 176.5", "m11: 177.6")
    os.utime(path, ns=(hour_ago, hour_ago))  # size and mtime as before the edit
    assert vessel_setup(str(path)).design.m11 == 177.6 and len(reads) == 4

    path.unlink()  # gone: the lookup's own error
    with pytest.raises(ValueError, match=r"boat\.yaml: file not found"):
        vessel_setup(str(path))
