import os
from glob import glob

from setuptools import find_packages, setup

package_name = "iqv_controller"


def _params_files(*suffixes: str) -> list[tuple[str, list[str]]]:
    """This package's node params files from the workspace's config/nodes and config/real_vessel (named
    ``*_<suffix>.yaml``), installed to share/<package>/config/<folder>/ where ``ros2 launch`` finds them."""
    config = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "config")
    out = []
    for folder in ("nodes", "real_vessel"):
        files = sorted(f for s in suffixes for f in glob(os.path.join(config, folder, f"*_{s}.yaml")))
        if files:
            out.append((f"share/{package_name}/config/{folder}", [os.path.relpath(f, os.getcwd()) for f in files]))
    return out


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ]
    + _params_files("controller", "allocator"),
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IQV maintainers",
    maintainer_email="maintainers@users.noreply.iqvmarine.example",
    description="IQV and CL trajectory-tracking controllers and the controller node",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "controller_node = iqv_controller.controller_node:main",
            "thrust_allocator_node = iqv_controller.thrust_allocator_node:main",
            "manoeuvre_node = iqv_controller.manoeuvre_node:main",
        ],
    },
)
