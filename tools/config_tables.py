"""Write the configuration tables of docs/configuration.md from the blocks' declarations (iqv_vessel_sim.schema).

    tools/ros-env python tools/config_tables.py           # rewrite the tables in place
    tools/ros-env python tools/config_tables.py --check   # exit 1 if the file is out of date

Each table sits between ``<!-- block: NAME -->`` and ``<!-- end block -->``; the text around the
tables is the file's own. tests/unit/test_schema.py runs the check.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from iqv_controller.cl import CL_GAINS
from iqv_controller.factory import CONTROLLER_OPTIONS
from iqv_controller.iqv import IQV_GAINS
from iqv_controller.node_parameters import ALLOCATOR_NODE, CONTROLLER_NODE, MANOEUVRE_NODE
from iqv_metrics.bag.node_parameters import RECORDER_NODE, REPLAY_NODE
from iqv_metrics.campaigns.spec import CAMPAIGN, DISTRIBUTION_BLOCKS
from iqv_metrics.scenario import METRICS, SCENARIO
from iqv_metrics.tuning.spec import CAMPAIGN_REF, GAIN_RANGE, OBJECTIVE, SEARCH, TUNING
from iqv_metrics.tuning.stability import STABILITY
from iqv_trajectory.node_parameters import TRAJECTORY_NODE
from iqv_trajectory.trajectories import TRAJECTORY_BLOCKS
from iqv_vessel_sim.current import CURRENT
from iqv_vessel_sim.model import THRUSTER, VESSEL, VESSEL_FILE, VESSEL_LIMITS
from iqv_vessel_sim.schema import Block
from iqv_vessel_sim.sim.disturbances import (
    DISTURBANCE_CONSTANT,
    DISTURBANCE_SINUSOIDS,
    SINUSOID_AXIS,
    SINUSOID_TERM,
)
from iqv_vessel_sim.sim.sensors import SENSORS
from iqv_vessel_sim.sim.settings import ACTUATORS, SIMULATION
from iqv_vessel_sim.sim.sim_parameters import SIM_NODE
from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS

DOC = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
#: marker name -> (block, key prefix shown in the table)
BLOCKS: dict[str, tuple[Block, str]] = {
    "controller": (CONTROLLER_OPTIONS, "controller."),
    "iqv_gains": (IQV_GAINS, "controller.gains."),
    "cl_gains": (CL_GAINS, "controller.gains."),
    "simulation": (SIMULATION, ""),
    "scenario": (SCENARIO, ""),
    "vessel": (VESSEL, "vessel."),
    "vessel_file": (VESSEL_FILE, ""),
    "vessel_limits": (VESSEL_LIMITS, "limits."),
    "thruster": (THRUSTER, "thrusters[i]."),
    **{f"trajectory_{kind}": (block, "trajectory.") for kind, block in TRAJECTORY_BLOCKS.items()},
    "disturbance_constant": (DISTURBANCE_CONSTANT, "disturbance."),
    "disturbance_sinusoids": (DISTURBANCE_SINUSOIDS, "disturbance."),
    "sinusoid_axis": (SINUSOID_AXIS, "disturbance.AXIS."),
    "sinusoid_term": (SINUSOID_TERM, "disturbance.AXIS.terms[i]."),
    "current": (CURRENT, "current."),
    "plant_thrusters": (ALLOCATOR_WEIGHTS, "plant_thrusters."),
    "metrics": (METRICS, "metrics."),
    "campaign": (CAMPAIGN, ""),
    **{f"distribution_{kind}": (block, "random.FACTOR.") for kind, block in DISTRIBUTION_BLOCKS.items()},
    "sensors": (SENSORS, "sensors."),
    "actuators": (ACTUATORS, "actuators."),
    "tuning": (TUNING, ""),
    "tuning_gain_range": (GAIN_RANGE, "gains.GAIN."),
    "tuning_campaign_ref": (CAMPAIGN_REF, "train."),
    "tuning_objective": (OBJECTIVE, "objective."),
    "tuning_search": (SEARCH, "search."),
    "tuning_stability": (STABILITY, "stability."),
    # each node's parameters (the names are the parameters'; gains.*: the gains tables)
    "node_vessel_sim": (SIM_NODE, ""),
    "node_trajectory": (TRAJECTORY_NODE, ""),
    "node_controller": (CONTROLLER_NODE, ""),
    "node_thrust_allocator": (ALLOCATOR_NODE, ""),
    "node_manoeuvre": (MANOEUVRE_NODE, ""),
    "node_recorder": (RECORDER_NODE, ""),
    "node_replay": (REPLAY_NODE, ""),
}
MARKER = re.compile(r"(<!-- block: (\w+) -->\n)(.*?)(<!-- end block -->)", re.S)


def render(text: str) -> str:
    def table(m: re.Match[str]) -> str:
        name = m.group(2)
        if name not in BLOCKS:
            raise SystemExit(f"{DOC}: unknown block {name!r}; known: {', '.join(BLOCKS)}")
        block, prefix = BLOCKS[name]
        return f"{m.group(1)}{block.markdown_table(prefix)}\n{m.group(4)}"

    out = MARKER.sub(table, text)
    missing = set(BLOCKS) - {m[1] for m in MARKER.findall(text)}
    if missing:
        raise SystemExit(f"{DOC}: no table for {', '.join(sorted(missing))}")
    return out


def main(argv: list[str]) -> int:
    text = DOC.read_text(encoding="utf-8")
    new = render(text)
    if "--check" in argv:
        if new != text:
            print(f"{DOC} is out of date: run tools/ros-env python tools/config_tables.py", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
