"""A controller block is validated once between the YAML and each consumer.

Every validation of a gains block goes through ``Block.validate`` of ``controller.gains``
(IQV_GAINS or CL_GAINS); the tests count those calls while a scenario is loaded and then
handed to the engine, the batch kernel's packing, the node parameters, the tuning
objective and the controller node (built in-process from the params file the node set
writes, as iqv-experiment's start-up check builds it).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from iqv_controller.cl import ClGains
from iqv_controller.factory import ControllerSpec, build_controller, controller_spec
from iqv_controller.iqv import IqvGains
from iqv_metrics.nodeset.parameters import node_parameters, write_params_file
from iqv_metrics.offline import batch, engine
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.schema import Block

GAINS_BLOCK = "controller.gains"


class Counter:
    def __init__(self) -> None:
        self.calls = 0


@pytest.fixture
def gain_validations(monkeypatch: pytest.MonkeyPatch) -> Iterator[Counter]:
    counter = Counter()
    original = Block.validate

    def counting(self: Block, value: Any, where: str) -> Any:
        if self.name == GAINS_BLOCK:
            counter.calls += 1
        return original(self, value, where)

    monkeypatch.setattr(Block, "validate", counting)
    yield counter


def test_the_counter_sees_a_validation(gain_validations: Counter) -> None:
    controller_spec({"type": "iqv", "gains": {"k_x": 2.0}})
    assert gain_validations.calls == 1
    with pytest.raises(ValueError, match="controller.gains.k_x"):
        controller_spec({"type": "iqv", "gains": {"k_x": -1.0}})


def test_a_scenario_validates_its_gains_once_for_every_consumer(gain_validations: Counter, tmp_path: Path) -> None:
    scenario = load_scenario("kambara_cycloid_var.yaml", ["duration=1.5"])
    assert gain_validations.calls == 1
    assert isinstance(scenario.controller, ControllerSpec) and isinstance(scenario.controller.gains, IqvGains)
    assert scenario.controller.gains.k_x == scenario.controller_cfg["gains"]["k_x"]

    result = engine.run(scenario)  # builds its controller from the spec
    assert result.ok
    batch.pack([scenario])  # the kernel's arguments from the same spec
    params = node_parameters(scenario)
    write_params_file(tmp_path / "controller.yaml", "iqv_controller", params["controller"])
    assert gain_validations.calls == 1, "a consumer validated the gains again"
    # the node parameters carry every gain of the spec
    assert params["controller"]["gains.k_x"] == scenario.controller.gains.k_x
    assert params["controller"]["gains.gamma_mode"] == scenario.controller.gains.gamma_mode


def test_build_from_a_spec_validates_nothing(gain_validations: Counter) -> None:
    scenario = load_scenario("sirene_linear_const.yaml")
    before = gain_validations.calls
    for _ in range(3):
        build_controller(scenario.design_vessel, scenario.controller)
        scenario.make_controller()
    assert gain_validations.calls == before


def test_the_tuning_objective_validates_a_trial_once_per_chunk(gain_validations: Counter) -> None:
    from iqv_metrics.tuning import objective, spec

    scenarios = tuple(load_scenario("kambara_linear_const.yaml", ["duration=0.6"]) for _ in range(3))
    runs = spec.RunSet("three", scenarios)
    obj = spec.Objective()
    start = gain_validations.calls
    block = {"type": "iqv", "W": 0.2, "gains": {"k_x": 20.0}}
    records = objective.evaluate_runs(runs, block, [0, 1, 2], obj)
    assert [r.index for r in records] == [0, 1, 2] and not any(r.rejected for r in records)
    assert gain_validations.calls == start + 1
    bad = objective.evaluate_runs(runs, {"type": "iqv", "gains": {"k_x": -3.0}}, [0, 2], obj)
    assert [r.rejected is not None and "k_x" in r.rejected for r in bad] == [True, True]
    assert gain_validations.calls == start + 2


def test_the_controller_node_validates_its_gains_once_at_start_up(gain_validations: Counter, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from iqv_controller.controller_node import ControllerNode

    scenario = load_scenario("kambara_cycloid_var.yaml")
    params = node_parameters(scenario)["controller"]
    path = write_params_file(tmp_path / "controller.yaml", "iqv_controller", params)
    start = gain_validations.calls
    context = rclpy.Context()
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = ControllerNode(
            context=context,
            cli_args=["--ros-args", "--params-file", str(path)],
            use_global_arguments=False,
            start_parameter_services=False,
            enable_rosout=False,
        )
        try:
            assert node.lifecycle_state() == "active"  # autostart: configured and activated
            assert gain_validations.calls == start + 1, "start-up validated the gains more than once"
            result = node.set_parameters([Parameter("gains.k_x", Parameter.Type.DOUBLE, 30.0)])
            assert result[0].successful
            assert isinstance(node.spec.gains, IqvGains) and node.spec.gains.k_x == 30.0
            assert gain_validations.calls == start + 2, "a gain change validated more than once"
            refused = node.set_parameters([Parameter("gains.k_x", Parameter.Type.DOUBLE, -1.0)])
            assert not refused[0].successful and "k_x" in refused[0].reason
            assert isinstance(node.spec.gains, IqvGains) and node.spec.gains.k_x == 30.0
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


# --- a vessel file is validated once per process ----------------------------------------------

VESSEL_FILE_BLOCK = "vessel file"


@pytest.fixture
def vessel_file_validations(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, int]]:
    """Validations of a vessel file's mapping (model.VESSEL_FILE) by where they name, from cold caches."""
    from iqv_vessel_sim import model, vessel_setup

    monkeypatch.setattr(vessel_setup, "_FILES", {})
    monkeypatch.setattr(model, "_VESSEL_FILES", {})
    counts: dict[str, int] = {}
    original = Block.validate

    def counting(self: Block, value: Any, where: str | None = None, partial: bool = False) -> Any:
        if self.name == VESSEL_FILE_BLOCK:
            counts[str(where)] = counts.get(str(where), 0) + 1
        return original(self, value, where, partial)

    monkeypatch.setattr(Block, "validate", counting)
    yield counts


CAMPAIGN_1000 = """
name: thousand
seed: 7
runs: 500
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  plant_scale: {params: [m11, m22, N_r, X_abs_u_u], dist: uniform, low: -0.2, high: 0.2}
"""


def test_a_1000_run_campaign_validates_each_vessel_file_once(
    vessel_file_validations: dict[str, int], tmp_path: Path
) -> None:
    from iqv_metrics.campaigns.spec import load_campaign
    from iqv_vessel_sim.model import load_vessel

    path = tmp_path / "thousand.yaml"
    path.write_text(CAMPAIGN_1000, encoding="utf-8")
    campaign = load_campaign(path)
    assert campaign.total == 1000
    plants = [campaign.scenario(i) for i in range(campaign.total)]
    files = {str((CONFIG / "vessels" / name).resolve()): name for name in ("sirene.yaml", "kambara.yaml")}
    assert {files.get(where, where): n for where, n in vessel_file_validations.items()} == {
        "sirene.yaml": 1,
        "kambara.yaml": 1,
    }, "a vessel file was validated again (per run, or the plant after its factors)"
    # each run's plant is still its file's parameters times the run's factors, the rest the file's own
    kambara = load_vessel(CONFIG / "vessels" / "kambara.yaml")
    for scenario, columns in plants[500::97]:
        assert scenario.design_vessel == kambara
        for key in ("m11", "m22", "N_r", "X_abs_u_u"):
            assert getattr(scenario.vessel, key) == getattr(kambara, key) * columns[f"plant_scale.{key}"]
        assert scenario.vessel.m33 == kambara.m33 and scenario.vessel.limits == kambara.limits


def test_a_controller_is_built_to_check_it_once_per_design_and_spec(monkeypatch: pytest.MonkeyPatch) -> None:
    """scenario_from_dict builds the controller to refuse a bad one at load; runs that differ only in the
    plant share the design and the spec, so the build is done once for them; a refused pair is refused
    every time."""
    from iqv_metrics import scenario as module

    monkeypatch.setattr(module, "_BUILT", set())
    builds: list[str] = []
    original = module.Scenario.make_controller

    def counting(self: Any) -> Any:
        builds.append(self.name)
        return original(self)

    monkeypatch.setattr(module.Scenario, "make_controller", counting)
    for factor in (0.9, 1.0, 1.1):
        sc = load_scenario("kambara_cycloid_var.yaml", [f"vessel.plant_scale={{m11: {factor}}}", f"name=m11_{factor}"])
        assert sc.vessel.m11 == sc.design_vessel.m11 * factor
    assert builds == ["m11_0.9"]
    load_scenario("kambara_cycloid_var.yaml", ["controller.gains.k_x=30", "name=k_x"])  # another spec
    load_scenario("kambara_cycloid_var.yaml", ["vessel.overrides={m11: 180.0}", "name=m11"])  # another design
    assert builds == ["m11_0.9", "k_x", "m11"]
    pivot = 35.0 / 140.8  # CL's hand point on the pivot x* = m23/m22 (tests/unit/test_cl.py)
    sets = ["vessel.overrides={m23: 35.0}", f"controller.gains.hand_offset={pivot!r}"]
    for _ in range(2):
        with pytest.raises(ValueError, match="hand_offset: must differ from the pivot point"):
            load_scenario("cl_kambara_linear_current.yaml", sets)
    assert len(builds) == 5


# --- the paper's gains have one home: config/gains ---------------------------------------------

CONFIG = Path(__file__).resolve().parents[2] / "config"


def _file_gains(name: str) -> dict[str, float]:
    import yaml

    return yaml.safe_load((CONFIG / "gains" / name).read_text(encoding="utf-8"))


def test_scenarios_name_the_paper_gains_and_a_set_overrides_one_gain() -> None:
    eq70 = _file_gains("kambara_iqv_eq70.yaml")
    assert eq70 == {"k_x": 25.0, "k_psi": 1.2, "lambda_1": 0.1, "lambda_2": 0.1, "Gamma_1": 0.1, "Gamma_2": 0.1} | {
        "beta_1": 0.2,
        "beta_2": 0.01,
        "gamma": 10.0,
    }
    sc = load_scenario("kambara_cycloid_var.yaml")
    assert {k: getattr(sc.controller.gains, k) for k in eq70} == eq70
    assert sc.raw["controller"]["gains"] == eq70  # the manifest holds the values, not the file name
    tuned = load_scenario("kambara_cycloid_var.yaml", ["controller.gains.k_x=30"])
    assert isinstance(tuned.controller.gains, IqvGains)
    assert tuned.controller.gains.k_x == 30.0 and tuned.controller.gains.k_psi == eq70["k_psi"]
    cl = load_scenario("cl_sirene_linear_current.yaml")
    assert isinstance(cl.controller.gains, ClGains)
    assert cl.controller.gains.hand_offset == _file_gains("sirene_cl_eq78.yaml")["hand_offset"] == 1.5
    with pytest.raises(ValueError, match="controller.gains: .*controller_type"):
        load_scenario("kambara_cycloid_var.yaml", ["controller.gains=kambara_cl_eq79.yaml"])
    with pytest.raises(ValueError, match="controller.gains.*not found"):
        load_scenario("kambara_cycloid_var.yaml", ["controller.gains=no_such_gains.yaml"])


def test_the_gain_blocks_defaults_mirror_kambaras_paper_gains() -> None:
    """A controller block without gains runs Kambara's gains of the paper: the defaults of IQV_GAINS and
    CL_GAINS are a copy of config/gains/kambara_iqv_eq70.yaml and kambara_cl_eq79.yaml (the numerics do
    not read configuration files), held to them here."""
    from iqv_controller.cl import CL_GAINS
    from iqv_controller.iqv import IQV_GAINS

    for block, name in ((IQV_GAINS, "kambara_iqv_eq70.yaml"), (CL_GAINS, "kambara_cl_eq79.yaml")):
        defaults = {f.name: f.default for f in block.fields if f.kind == "number"}
        paper = _file_gains(name)
        assert {k: defaults[k] for k in paper} == paper, name
        assert set(defaults) - set(paper) <= {"delta_1", "delta_2"}  # the bounds mode's margins: not the paper's


def test_a_tuning_baseline_may_name_a_gains_file(tmp_path: Path) -> None:
    from iqv_metrics.tuning.spec import load_tuning

    text = (CONFIG / "tuning" / "kambara_iqv.yaml").read_text(encoding="utf-8")
    assert "\nbaseline: kambara_iqv_eq70.yaml" in text  # the shipped tuning names the paper's gains file
    named = load_tuning(CONFIG / "tuning" / "kambara_iqv.yaml")
    mapping = ", ".join(f"{k}: {v}" for k, v in _file_gains("kambara_iqv_eq70.yaml").items())
    lines = [f"baseline: {{{mapping}}}" if line.startswith("baseline:") else line for line in text.splitlines()]
    path = tmp_path / "kambara_iqv.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    for name in ("kambara_conditions.yaml",):
        (tmp_path / name).write_text((CONFIG / "tuning" / name).read_text(encoding="utf-8"), encoding="utf-8")
    inline = load_tuning(path)
    assert named.baseline == inline.baseline == _file_gains("kambara_iqv_eq70.yaml")
    assert named.study_identity() == inline.study_identity()  # the same study: --resume takes either


def _controller_node(path: Path) -> Any:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from iqv_controller.controller_node import ControllerNode

    context = rclpy.Context()
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        return ControllerNode(
            context=context,
            cli_args=["--ros-args", "--params-file", str(path)],
            use_global_arguments=False,
            start_parameter_services=False,
            enable_rosout=False,
        ), context
    except BaseException:
        rclpy.try_shutdown(context=context)
        raise


def test_the_controller_node_takes_a_gains_file_and_a_gain_overrides_it(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    import rclpy

    sirene = (CONFIG / "nodes" / "sirene_controller.yaml").read_text(encoding="utf-8")
    assert "gains_file: sirene_iqv_eq69.yaml" in sirene
    path = tmp_path / "controller.yaml"
    path.write_text(sirene.rstrip("\n") + "\n    gains:\n      k_x: 7.0\n    autostart: false\n", encoding="utf-8")
    node, context = _controller_node(path)
    try:
        eq69 = _file_gains("sirene_iqv_eq69.yaml")
        assert isinstance(node.spec.gains, IqvGains) and node.spec.gains.k_x == 7.0
        assert {k: getattr(node.spec.gains, k) for k in eq69 if k != "k_x"} == {
            k: v for k, v in eq69.items() if k != "k_x"
        }
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("gains_file: no_such_file.yaml", "gains_file.*not found"),
        ("gains_file: kambara_cl_eq79.yaml", "gains_file.*controller_type"),
        ("gains_file: BAD", "gains_file .*k_z: unknown key"),
    ],
)
def test_a_bad_gains_file_stops_the_node_naming_it(tmp_path: Path, content: str, message: str) -> None:
    pytest.importorskip("rclpy")
    bad = tmp_path / "bad_gains.yaml"
    bad.write_text("k_x: 2.0\nk_z: 1.0\n", encoding="utf-8")
    content = content.replace("BAD", str(bad))
    path = tmp_path / "controller.yaml"
    path.write_text(
        f"iqv_controller:\n  ros__parameters:\n    vessel_file: kambara.yaml\n    autostart: false\n    {content}\n",
        encoding="utf-8",
    )
    with pytest.raises(Exception, match=message):
        _controller_node(path)


def test_an_unknown_parameter_is_refused_before_the_controller_activates(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rclpy")
    path = tmp_path / "controller.yaml"
    path.write_text(
        "iqv_controller:\n  ros__parameters:\n    vessel_file: kambara.yaml\n    use_sim_time: false\n"
        "    no_such_param: 1.0\n",
        encoding="utf-8",
    )
    with pytest.raises(ValueError, match="no_such_param"):
        _controller_node(path)
    err = capfd.readouterr().err
    assert "active: answering" not in err and "configured:" not in err
