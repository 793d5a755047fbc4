"""docs/controller.md names every parameter the controller node declares and every diagnostics counter."""

from __future__ import annotations

import re

import rclpy

from iqv_controller.controller_node import ControllerNode
from iqv_controller.runtime import COUNTERS

from node_harness import ROOT, fresh_domain

DOC = ROOT / "docs" / "controller.md"
NOT_OURS = {"start_type_description_service"}  # rclpy's own


def test_docs_name_every_parameter_and_counter():
    text = DOC.read_text(encoding="utf-8")
    named = set(re.findall(r"`([A-Za-z_][A-Za-z0-9_.]*)`", text))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    try:
        node = ControllerNode(context=context)
        params = set(node._parameters) - NOT_OURS
        stats = set(node.run_stats())
        node.destroy_node()
    finally:
        context.try_shutdown()
    gains = {p for p in params if p.startswith("gains.") and p != "gains.gamma_mode"}
    missing = sorted(p for p in params - gains if p not in named)
    missing += sorted(g for g in gains if g.split(".", 1)[1] not in named)
    assert not missing, f"docs/controller.md does not name the parameters {missing}"
    undocumented = sorted((set(COUNTERS) | stats) - named)
    assert not undocumented, f"docs/controller.md does not name the diagnostics keys {undocumented}"
