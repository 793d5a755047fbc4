"""The four ament_python packages: declared correctly, and installed where ``ros2 run`` looks.

The declaration checks read the source tree and run under plain pytest. The
installation checks need the colcon build and the ROS environment
(``tools/ros-env``, as ``make test`` does); they are skipped only when
``ament_index_python`` cannot be imported at all.
"""

from __future__ import annotations

import configparser
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: package -> console scripts it installs to lib/<package>/
EXECUTABLES: dict[str, dict[str, str]] = {
    "iqv_vessel_sim": {"vessel_sim_node": "iqv_vessel_sim.sim.sim_node:main"},
    "iqv_trajectory": {"trajectory_node": "iqv_trajectory.trajectory_node:main"},
    "iqv_controller": {
        "controller_node": "iqv_controller.controller_node:main",
        "thrust_allocator_node": "iqv_controller.thrust_allocator_node:main",
        "manoeuvre_node": "iqv_controller.manoeuvre_node:main",
    },
    "iqv_metrics": {
        "recorder_node": "iqv_metrics.bag.recorder_node:main",
        "replay_node": "iqv_metrics.bag.replay_node:main",
        "iqv-offline": "iqv_metrics.offline.cli:main",
        "iqv-reproduce": "iqv_metrics.reproduction.reproduce:main",
        "iqv-experiment": "iqv_metrics.nodeset.cli:main",
        "iqv-metrics": "iqv_metrics.evaluation.evaluate_cli:main",
        "iqv-campaign": "iqv_metrics.campaigns.cli:command",
        "iqv-tune": "iqv_metrics.tuning.cli:command",
        "iqv-analyze": "iqv_metrics.analysis.cli:main",
        "iqv-identify": "iqv_metrics.identification.cli:main",
        "iqv-manoeuvre": "iqv_metrics.identification.cli:manoeuvre_main",
    },
}
PACKAGES = tuple(EXECUTABLES)

#: workspace packages each package must declare
SIBLINGS = {
    "iqv_vessel_sim": set(),
    "iqv_trajectory": {"iqv_vessel_sim"},
    "iqv_controller": {"iqv_vessel_sim", "iqv_trajectory"},
    "iqv_metrics": {"iqv_vessel_sim", "iqv_trajectory", "iqv_controller"},
}
COMMON_DEPS = {
    "rclpy",
    "std_msgs",
    "geometry_msgs",
    "nav_msgs",
    "sensor_msgs",
    "trajectory_msgs",
    "rosgraph_msgs",
    "python3-numpy",
    "python3-yaml",
}


def _config_files() -> list[Path]:
    return sorted(p.relative_to(ROOT / "config") for p in (ROOT / "config").rglob("*") if p.is_file())


# --- declarations (source tree only) -----------------------------------------

#: Python module -> the rosdep key that provides it (ROS packages: the module's own name).
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "tqdm": "python3-tqdm",
    "mcap": "mcap-ros2-support",  # the pip package that the key installs brings mcap
    "mcap_ros2": "mcap-ros2-support",
}
#: Modules with no rosdep key: named in a comment of the package.xml (and in the README's pip line).
PIP_ONLY = {"dask", "distributed", "pyarrow", "optuna", "cmaes"}


def _third_party_imports(pkg: str) -> set[str]:
    import ast
    import sys

    found: set[str] = set()
    for path in (ROOT / "src" / pkg / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and not m.startswith("iqv_") and m != "__future__"}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_every_runtime_dependency(pkg: str) -> None:
    """What the package's code imports is declared (rosdep key) or, pip-only, named in a comment."""
    text = (ROOT / "src" / pkg / "package.xml").read_text(encoding="utf-8")
    root = ET.fromstring(text)
    deps = {e.text or "" for tag in ("depend", "exec_depend") for e in root.iter(tag)}
    missing = []
    for module in sorted(_third_party_imports(pkg)):
        if module in PIP_ONLY:
            if module not in text.split("<test_depend>")[0]:
                missing.append(f"{module} (pip-only: name it in a comment)")
        elif ROSDEP_KEYS.get(module, module) not in deps:
            missing.append(f"{module} -> <exec_depend>{ROSDEP_KEYS.get(module, module)}</exec_depend>")
    assert not missing, f"{pkg}/package.xml: {missing}"


def test_the_dependency_check_sees_imports() -> None:
    assert {"numpy", "rclpy", "yaml"} <= _third_party_imports("iqv_vessel_sim")
    assert {"dask", "optuna", "mcap"} <= _third_party_imports("iqv_metrics")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_format3_ament_python(pkg: str) -> None:
    root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("export/build_type") == "ament_python"
    maintainer = root.find("maintainer")
    assert root.findtext("license") and maintainer is not None and maintainer.get("email")
    deps = {e.text or "" for tag in ("depend", "exec_depend") for e in root.iter(tag)}
    expected = COMMON_DEPS | SIBLINGS[pkg] | ({"python3-matplotlib"} if pkg == "iqv_metrics" else set())
    assert expected <= deps, f"{pkg}/package.xml lacks {sorted(expected - deps)}"
    unknown_siblings = {d for d in deps if d.startswith("iqv_")} - SIBLINGS[pkg]
    assert not unknown_siblings, f"{pkg} must not depend on {sorted(unknown_siblings)} (dependency cycle)"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_cfg_installs_scripts_to_lib_pkg(pkg: str) -> None:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "src" / pkg / "setup.cfg")
    assert cfg.get("install", "install_scripts") == f"$base/lib/{pkg}"
    assert cfg.get("develop", "script_dir") == f"$base/lib/{pkg}"
    assert (ROOT / "src" / pkg / "resource" / pkg).is_file(), "ament index marker missing"


# --- installation (needs the colcon build and the ROS environment) ----------------


@pytest.fixture(scope="module")
def ament_index():
    packages = pytest.importorskip(
        "ament_index_python.packages",
        reason="ament_index_python not importable: run under tools/ros-env (make test) for the install checks",
    )
    if not os.environ.get("AMENT_PREFIX_PATH"):
        pytest.fail("AMENT_PREFIX_PATH is not set: run the tests through tools/ros-env (make test)")
    return packages


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_prefix_resolves_to_this_workspace(ament_index, pkg: str) -> None:
    prefix = Path(ament_index.get_package_prefix(pkg))
    assert prefix.resolve() == (ROOT / "install" / pkg).resolve(), (
        f"{pkg} resolves to {prefix}, not this checkout's install space (stale environment?)"
    )


@pytest.mark.parametrize("pkg", PACKAGES)
def test_executables_installed_where_ros2_run_looks(ament_index, pkg: str) -> None:
    lib = Path(ament_index.get_package_prefix(pkg)) / "lib" / pkg
    for exe in EXECUTABLES[pkg]:
        path = lib / exe
        assert path.is_file(), f"{path} missing"
        assert os.access(path, os.X_OK), f"{path} not executable"
        shebang = path.read_text().splitlines()[0]
        assert shebang.startswith("#!")
        interpreter = shebang[2:].split()[0]
        assert os.access(interpreter, os.X_OK), f"{path}: interpreter {interpreter} does not exist"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_entry_points_map_to_the_named_modules(ament_index, pkg: str) -> None:
    from importlib.metadata import distribution

    eps = {ep.name: ep.value for ep in distribution(pkg).entry_points if ep.group == "console_scripts"}
    assert eps == EXECUTABLES[pkg]


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_installed_and_current(ament_index, pkg: str) -> None:
    share = Path(ament_index.get_package_share_directory(pkg))
    installed = share / "package.xml"
    assert installed.is_file()
    assert installed.read_bytes() == (ROOT / "src" / pkg / "package.xml").read_bytes(), (
        f"{installed} differs from the source: rebuild (tools/bootstrap.sh)"
    )


#: a node params file's owner, by the file name's end (config/nodes, config/real_vessel)
PARAMS_OWNERS = {
    "_controller.yaml": "iqv_controller",
    "_allocator.yaml": "iqv_controller",
    "_trajectory.yaml": "iqv_trajectory",
}


def _owner(rel: Path) -> str:
    if rel.parts[0] in ("nodes", "real_vessel"):
        for suffix, pkg in PARAMS_OWNERS.items():
            if rel.name.endswith(suffix):
                return pkg
    return "iqv_vessel_sim"


def test_config_tree_installed_each_params_file_in_its_package_share(ament_index) -> None:
    shares = {pkg: Path(ament_index.get_package_share_directory(pkg)) / "config" for pkg in PACKAGES}
    vessels = sorted(p.name for p in (shares["iqv_vessel_sim"] / "vessels").glob("*.yaml"))
    assert vessels == sorted(p.name for p in (ROOT / "config" / "vessels").glob("*.yaml"))
    assert vessels, "no vessel files installed"
    owners = {_owner(rel) for rel in _config_files()}
    assert owners == {"iqv_vessel_sim", "iqv_controller", "iqv_trajectory"}, owners
    for rel in _config_files():
        share = shares[_owner(rel)]
        assert (share / rel).is_file(), f"config/{rel} not installed in {share}"
        assert (share / rel).read_bytes() == (ROOT / "config" / rel).read_bytes(), f"config/{rel} stale"
        for other, elsewhere in shares.items():  # one copy: in its own package's share only
            assert other == _owner(rel) or not (elsewhere / rel).exists(), f"config/{rel} also in {other}'s share"
