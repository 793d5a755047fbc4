import os
from glob import glob

from setuptools import find_packages, setup

package_name = "iqv_metrics"


def _here(pattern: str) -> list[str]:
    """Files next to this setup.py matching ``pattern``, relative to the working directory (as setuptools expects)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return sorted(os.path.relpath(p, os.getcwd()) for p in glob(os.path.join(here, pattern)))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the node sets' launch files and the viewers' configurations (docs/launch.md)
        ("share/" + package_name + "/launch", _here("launch/*.launch.py")),
        ("share/" + package_name + "/viewers", _here("viewers/*.rviz") + _here("viewers/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IQV maintainers",
    maintainer_email="maintainers@users.noreply.iqvmarine.example",
    description="MCAP recorder, offline evaluator, replay and experiment runner",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "recorder_node = iqv_metrics.bag.recorder_node:main",
            "replay_node = iqv_metrics.bag.replay_node:main",
            "iqv-offline = iqv_metrics.offline.cli:main",
            "iqv-reproduce = iqv_metrics.reproduction.reproduce:main",
            "iqv-experiment = iqv_metrics.nodeset.cli:main",
            "iqv-metrics = iqv_metrics.evaluation.evaluate_cli:main",
            "iqv-campaign = iqv_metrics.campaigns.cli:command",
            "iqv-tune = iqv_metrics.tuning.cli:command",
            "iqv-analyze = iqv_metrics.analysis.cli:main",
            "iqv-identify = iqv_metrics.identification.cli:main",
            "iqv-manoeuvre = iqv_metrics.identification.cli:manoeuvre_main",
        ],
    },
)
