"""The layer rules of the packages, checked on every import statement (function-level ones too).

    iqv_vessel_sim (core, pure) <- iqv_vessel_sim.ros <- the nodes
    iqv_vessel_sim (core) <- iqv_vessel_sim.sim <- iqv_metrics.experiments   (nothing else imports sim)
    core <- iqv_trajectory <- iqv_controller <- iqv_metrics.experiments
    iqv_metrics.bag <- iqv_metrics.evaluation <- iqv_metrics.experiments

and numerics never import rclpy or message packages. A second check imports the controller and
trajectory nodes in a fresh interpreter and lists what they loaded: a user who runs them against a
real vessel driver loads none of the simulator.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROS_PACKAGES = (
    "rclpy",
    "rcl_interfaces",
    "lifecycle_msgs",
    "nav_msgs",
    "geometry_msgs",
    "std_msgs",
    "sensor_msgs",
    "trajectory_msgs",
    "rosgraph_msgs",
    "diagnostic_msgs",
    "std_srvs",
    "builtin_interfaces",
    "visualization_msgs",
)

#: Imports that cross a layer on purpose, each with its reason.
ALLOWED = {
    # the recorder's scenario_file parameter and iqv-metrics --scenario validate a scenario file,
    # which only the scenario schema (experiments) can do; both import it lazily, on that path only
    ("iqv_metrics.bag.recorder_node", "iqv_metrics.experiments.scenario"),
    ("iqv_metrics.evaluation.evaluate_cli", "iqv_metrics.experiments.scenario"),
    # iqv-metrics --odom-topic recomputes the tracking errors from another odometry track with the
    # controllers' own formula (one home); imported lazily, on that path only
    ("iqv_metrics.evaluation.evaluate_cli", "iqv_controller.errors"),
}


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = rel.parts[1:]  # src/<pkg>/<pkg>/...
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{alias.name}" for alias in node.names)  # "from pkg import module"
    return found


def all_modules() -> dict[str, set[str]]:
    out = {}
    for path in SRC.glob("*/*/**/*.py"):
        if "setup.py" == path.name or "/test/" in str(path):
            continue
        out[module_name(path)] = imports_of(path)
    return out


MODULES = all_modules()


def layer(module: str) -> str:
    if "." not in module:
        return "package"  # a package's own __init__
    if module.startswith("iqv_vessel_sim.sim"):
        return "sim"
    if module.startswith("iqv_vessel_sim.ros"):
        return "ros"
    if module.startswith("iqv_vessel_sim"):
        return "core"
    if module.startswith("iqv_trajectory"):
        return "trajectory"
    if module.startswith("iqv_controller"):
        return "controller"
    for sub in ("bag", "evaluation", "experiments"):
        if module.startswith(f"iqv_metrics.{sub}"):
            return sub
    return "other"


#: layer -> the layers it may import (its own always).
MAY_IMPORT = {
    "package": set(),
    "core": set(),
    "ros": {"core"},
    "sim": {"core", "ros"},
    "trajectory": {"core", "ros"},
    "controller": {"core", "ros", "trajectory"},
    "bag": {"core", "ros"},
    "evaluation": {"core", "ros", "bag"},
    "experiments": {"core", "ros", "sim", "trajectory", "controller", "bag", "evaluation"},
}


def is_node_adapter(module: str) -> bool:
    leaf = module.rpartition(".")[2]
    return layer(module) == "ros" or leaf.endswith("_node") or module == "iqv_metrics.experiments.experiment"


def test_the_tree_is_found():
    assert "iqv_controller.controller_node" in MODULES and "iqv_vessel_sim.sim.plant" in MODULES
    assert len(MODULES) > 40


@pytest.mark.parametrize("module", sorted(MODULES))
def test_layer_rules(module):
    mine = layer(module)
    assert mine in MAY_IMPORT, f"{module}: outside every layer"
    bad = []
    for target in MODULES[module]:
        if not target.startswith("iqv_") or any(module == m and target.startswith(t) for m, t in ALLOWED):
            continue
        theirs = layer(target)
        if theirs == "package":
            continue  # "from pkg import module": the module itself is checked
        if theirs != mine and theirs not in MAY_IMPORT[mine]:
            bad.append(f"{target} ({theirs})")
    assert not bad, f"{module} ({mine}) imports {bad}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not is_node_adapter(m)))
def test_numerics_never_import_ros(module):
    ros = sorted(t for t in MODULES[module] if t.split(".")[0] in ROS_PACKAGES)
    assert not ros, f"{module} is numerics or a tool but imports {ros}"


def test_the_rule_checker_catches_a_violation(tmp_path):
    """The checker itself: a core module importing the simulator and a relative cross-layer import."""
    pkg = tmp_path / "iqv_vessel_sim" / "iqv_vessel_sim"
    pkg.mkdir(parents=True)
    bad = pkg / "bad.py"
    bad.write_text("def f():\n    from .sim import plant\n    import rclpy\n")
    global SRC
    saved, SRC = SRC, tmp_path
    try:
        found = imports_of(bad)
    finally:
        SRC = saved
    assert "iqv_vessel_sim.sim.plant" in found and "rclpy" in found
    assert layer("iqv_vessel_sim.sim.plant") not in MAY_IMPORT["core"]


@pytest.mark.parametrize("node", ["iqv_controller.controller_node", "iqv_trajectory.trajectory_node"])
def test_nodes_load_no_simulator(node):
    pytest.importorskip("rclpy")
    code = (
        f"import sys, {node}\n"
        "print(' '.join(m for m in sys.modules if m.startswith(('iqv_vessel_sim.sim', 'iqv_metrics'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"importing {node} loads {out.stdout.strip()}"
