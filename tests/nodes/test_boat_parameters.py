"""The boat's settings reach the controller node: its saturation set, and its warnings about gains
beyond the documented bounds (docs/tuning.md)."""

from __future__ import annotations

from iqv_metrics.nodeset.parameters import node_parameters
from iqv_metrics.scenario import load_scenario

from node_harness import fresh_domain, log_text, start, stop, wait_for


def test_the_controller_takes_the_envelope_and_warns_of_gains_beyond_the_bounds(tmp_path):
    sc = load_scenario("catamaran_circle.yaml", ["controller.saturation=envelope", "controller.gains.k_x=8.0"])
    params = node_parameters(sc)["controller"]
    assert params["saturation"] == "envelope"
    params.update(use_sim_time=False, wait_for_subscribers=0)
    proc = start("controller", params, tmp_path, fresh_domain())
    try:
        # (k_x + lambda_1) (T + dt/2) = 9 x 0.225 s = 2.02 > 1 (docs/tuning.md)
        wait_for(
            lambda: "gains: k_x + lambda_1" in log_text(proc) and "2.02 > 1" in log_text(proc),
            30.0,
            f"the bound warning\n{log_text(proc)}",
        )
        assert proc.alive()
    finally:
        assert stop(proc) == 0
