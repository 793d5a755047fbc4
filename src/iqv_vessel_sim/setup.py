import os
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

package_name = "iqv_vessel_sim"


#: params files of other packages' nodes (config/{nodes,real_vessel}/*_<suffix>.yaml): each installs its own
OTHER_NODES_SUFFIXES = ("_controller.yaml", "_allocator.yaml", "_trajectory.yaml")


def _belongs_elsewhere(path: str) -> bool:
    folder = os.path.basename(os.path.dirname(path))
    return folder in ("nodes", "real_vessel") and path.endswith(OTHER_NODES_SUFFIXES)


def _config_data_files() -> list[tuple[str, list[str]]]:
    """The workspace's config/ tree, installed to share/<package>/config/.

    config/ lives two levels above this file (the repository root). Source
    paths are made relative to the working directory, as setuptools expects.
    """
    here = Path(__file__).resolve().parent
    config = here.parent.parent / "config"
    if not (config / "vessels").is_dir():
        raise RuntimeError(f"{config}/vessels not found: {package_name} must be built from the IQV workspace")
    entries: dict[str, list[str]] = {}
    for path in sorted(glob(str(config / "**" / "*"), recursive=True)):
        if not os.path.isfile(path):
            continue
        if _belongs_elsewhere(path):
            continue
        rel_dir = os.path.relpath(os.path.dirname(path), config)
        dest = os.path.normpath(os.path.join("share", package_name, "config", rel_dir))
        entries.setdefault(dest, []).append(os.path.relpath(path, os.getcwd()))
    return sorted(entries.items())


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ]
    + _config_data_files(),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IQV maintainers",
    maintainer_email="maintainers@users.noreply.iqvmarine.example",
    description="3-DOF marine vessel models, disturbances, integrators and the simulator node",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "vessel_sim_node = iqv_vessel_sim.sim.sim_node:main",
        ],
    },
)
