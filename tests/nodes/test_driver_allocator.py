"""Driver mode (--no-sim) gives thrust_allocator_node the scenario's allocation weights, and the node
logs the weights it allocates with at start-up."""

from __future__ import annotations

from iqv_metrics.nodeset.parameters import driver_node_parameters, node_parameters
from iqv_metrics.scenario import load_scenario

from node_harness import fresh_domain, log_text, start, stop, wait_for


def test_driver_mode_gives_the_allocator_the_scenarios_weights_and_it_logs_them(tmp_path):
    sc = load_scenario("catamaran_circle.yaml", ["plant_thrusters={yaw_weight: 2.0}", "plant_saturation=false"])
    params = driver_node_parameters(node_parameters(sc, pacing="realtime"), sc)
    assert params["allocator"]["yaw_weight"] == 2.0 and params["allocator"]["sway_weight"] == 1.0
    plain = load_scenario("catamaran_circle.yaml")
    assert driver_node_parameters(node_parameters(plain, pacing="realtime"), plain)["allocator"]["yaw_weight"] == 1.0
    proc = start("allocator", params["allocator"], tmp_path, fresh_domain())
    try:
        wait_for(lambda: "weights yaw 2, sway 1" in log_text(proc), 30.0, f"the weights logged\n{log_text(proc)}")
    finally:
        assert stop(proc) == 0
