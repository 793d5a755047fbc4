"""The layer rules of the packages and of the lab's rooms, checked on every import statement.

    iqv_vessel_sim (core, pure) <- iqv_vessel_sim.ros <- the nodes
    core <- iqv_vessel_sim.sim <- {scenario, offline, nodeset, analysis, identification}   (nothing else)
    core <- iqv_trajectory <- iqv_controller <- scenario
    scenario <- bag <- evaluation <- offline <- {nodeset, campaigns, reproduction, analysis} <- tuning
    {sim, bag, evaluation, offline} <- identification   (vessel files fitted to recordings)
    nodeset <- the launch files (src/iqv_metrics/launch/*.launch.py)
    analysis <- reproduction   (the report explains cells by the linearised loop)

An arrow means "may be imported by". Function-level imports count as much as module-level ones,
there is no list of exceptions, no import circle between modules, and numerics never import
rclpy or message packages. A second check imports the controller and trajectory nodes in a
fresh interpreter and lists what they loaded: a user who runs them against a real vessel driver
loads none of the simulator. docs/architecture.md explains the rooms.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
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


#: The lab's rooms in iqv_metrics, each a sub-package (or, for scenario, one module).
ROOMS = (
    "scenario",
    "bag",
    "evaluation",
    "offline",
    "nodeset",
    "campaigns",
    "tuning",
    "reproduction",
    "analysis",
    "identification",
)


def layer(module: str) -> str:
    if module.startswith("launch."):
        return "launch"  # src/<pkg>/launch/*.launch.py, the launch files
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
    room = module.split(".")[1]
    if module.startswith("iqv_metrics.") and room in ROOMS:
        return room
    return "other"


_LAB_BASE = {"core", "ros", "trajectory", "controller"}
#: layer -> the layers it may import (its own always).
MAY_IMPORT = {
    "package": set(),
    "core": set(),
    "ros": {"core"},
    "sim": {"core", "ros"},
    "trajectory": {"core", "ros"},
    "controller": {"core", "ros", "trajectory"},
    "scenario": _LAB_BASE | {"sim"},  # the scenario names the simulation: its settings and disturbances
    "bag": _LAB_BASE | {"scenario"},
    "evaluation": _LAB_BASE | {"scenario", "bag"},
    "offline": _LAB_BASE | {"sim", "scenario", "bag", "evaluation"},
    "nodeset": _LAB_BASE | {"sim", "scenario", "bag", "evaluation", "offline"},
    "campaigns": _LAB_BASE | {"scenario", "bag", "evaluation", "offline"},
    "reproduction": _LAB_BASE | {"scenario", "bag", "evaluation", "offline", "analysis"},
    "analysis": _LAB_BASE | {"sim", "scenario", "evaluation", "offline"},
    "tuning": _LAB_BASE | {"scenario", "bag", "evaluation", "offline", "campaigns", "analysis"},
    # the fit, its validation on the plant, the manoeuvres' recordings (read and written through bag/)
    "identification": _LAB_BASE | {"sim", "scenario", "bag", "evaluation", "offline"},
    # the launch files start a node set as nodeset/ describes it, and nothing else
    "launch": {"nodeset"},
}


def is_node_adapter(module: str) -> bool:
    leaf = module.rpartition(".")[2]
    return layer(module) in ("ros", "nodeset") or leaf.endswith("_node")  # nodeset: runs the nodes from a process


def test_the_tree_is_found():
    assert "iqv_controller.controller_node" in MODULES and "iqv_vessel_sim.sim.plant" in MODULES
    assert len(MODULES) > 40


@pytest.mark.parametrize("module", sorted(MODULES))
def test_layer_rules(module):
    mine = layer(module)
    assert mine in MAY_IMPORT, f"{module}: outside every layer"
    bad = []
    for target in MODULES[module]:
        if not target.startswith("iqv_"):
            continue
        theirs = layer(target)
        if theirs == "package":
            continue  # "from pkg import module": the module itself is checked
        if theirs != mine and theirs not in MAY_IMPORT[mine]:
            bad.append(f"{target} ({theirs})")
    assert not bad, f"{module} ({mine}) imports {bad}"


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (a "from pkg import module" counted as the module)."""
    return {m: {t for t in MODULES[m] if t in MODULES and t != m and "." in t} for m in MODULES}


def find_circle(graph: dict[str, set[str]]) -> list[str]:
    """One import circle of ``graph`` (depth-first), or [] when there is none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return []

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return []


def test_no_import_circle():
    circle = find_circle(import_graph())
    assert not circle, "import circle: " + " -> ".join(circle)


def test_the_circle_finder_finds_one():
    assert find_circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_circle({"a": {"b"}, "b": set()}) == []


def test_every_lab_module_is_in_a_room():
    strays = sorted(m for m in MODULES if m.startswith("iqv_metrics.") and layer(m) == "other")
    assert not strays, f"modules of iqv_metrics outside every room: {strays}"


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


#: The longest a module may be (lines), and a function (lines, decorators excluded).
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 120
#: Functions still longer than MAX_FUNCTION_LINES, with the length they may not exceed: the nodes'
#: constructors (their parameters are declared inline), the CLIs' main and the kernel's loop (one
#: compiled body; split, numba leaves the pieces as calls). The list may only shrink.
LONG_FUNCTIONS = {
    "iqv_metrics.offline.batch_loop.run_one": 249,
    "iqv_metrics.evaluation.evaluate_cli.evaluate_recording": 141,
    "iqv_metrics.tuning.spec.load_tuning": 139,
}


def _functions(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[str, int]] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((f"{prefix}{child.name}", (child.end_lineno or child.lineno) - child.lineno + 1))
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")

    walk(tree, module_name(path) + ".")
    return out


def test_no_module_or_function_is_too_long():
    long_modules, long_functions = [], []
    for path in SRC.glob("*/*/**/*.py"):
        if path.name == "setup.py":
            continue
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_MODULE_LINES:
            long_modules.append(f"{module_name(path)} ({lines} lines)")
        for name, length in _functions(path):
            if length > LONG_FUNCTIONS.get(name, MAX_FUNCTION_LINES):
                long_functions.append(f"{name} ({length} lines)")
    assert not long_modules, f"modules over {MAX_MODULE_LINES} lines: {long_modules}"
    assert not long_functions, f"functions over {MAX_FUNCTION_LINES} lines (or longer than listed): {long_functions}"
