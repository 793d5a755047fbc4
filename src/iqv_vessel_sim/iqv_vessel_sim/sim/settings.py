"""The simulation settings a scenario file and the simulator node share, declared once.

The scenario keys ``dt``, ``control_period``, ``integrator``, ``plant_saturation``, ``start_pose``,
``start_velocity`` and the ``actuators`` block, and the simulator node's parameters of the same
names read these fields (default, unit, range, description): the scenario loader validates with them, the node
declares its parameters from them, and docs/configuration.md is written from
them (tools/config_tables.py).
"""

from __future__ import annotations

from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.sim.integrators import INTEGRATORS
from iqv_vessel_sim.sim.sensors import CONTROL_PERIOD

SIMULATION = Block(
    "scenario",
    (
        # stamps are integer nanoseconds; below a microsecond the step limit is reached within a second anyway
        Field("dt", 0.03, "s", "Integration step and sample period (t_k = k dt).", minimum=1e-6, maximum=10.0),
        Field(
            "integrator",
            "rk3",
            "",
            "Fixed-step integrator of the plant (rk3 = Bogacki-Shampine, ode3; rk4; euler).",
            kind="choice",
            choices=tuple(INTEGRATORS),
        ),
        Field(
            "plant_saturation",
            False,
            "",
            "Clip the command to the vessel's thrust limits (tau_u_max, tau_r_max) before integrating; "
            "wrench_applied then shows the clipped wrench.",
            kind="bool",
        ),
        CONTROL_PERIOD,
        Field(
            "start_pose",
            (0.0, 0.0, 0.0),
            "m, m, rad",
            "Initial pose [x, y, psi] in the NED earth frame (the paper's convention).",
            kind="vector",
            length=3,
        ),
        Field(
            "start_velocity",
            (0.0, 0.0, 0.0),
            "m/s, m/s, rad/s",
            "Initial body velocity [u, v, r] over ground in the FRD body frame; in a scenario also water: "
            "at rest in the water, R(psi0)^T [V_x, V_y] (the simulator node takes the three numbers).",
            kind="vector",
            length=3,
            choices=("water",),
        ),
    ),
)

#: The ``actuators`` block: the wrench's dead zone, after the plant_saturation box (absent: none).
ACTUATORS = Block(
    "actuators",
    (
        Field(
            "deadband_tau_u",
            0.0,
            "N",
            "Surge force commands with |tau_u| below this give no force (after plant_saturation).",
            minimum=0.0,
            maximum=1e9,
        ),
        Field(
            "deadband_tau_r",
            0.0,
            "N m",
            "Yaw moment commands with |tau_r| below this give no moment (after plant_saturation).",
            minimum=0.0,
            maximum=1e9,
        ),
        Field(
            "thruster_deadband",
            0.0,
            "N",
            "With plant_thrusters: a thruster whose allocated command has |c_i| below this gives no thrust "
            "(the achieved wrench then without it).",
            minimum=0.0,
            maximum=1e9,
        ),
    ),
    "The actuators' dead zones, on the wrench and on each thruster (the thrusters' lag: plant_thrusters).",
)
