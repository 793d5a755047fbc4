"""The batch kernel's packed layout: what one run's float and int rows hold, and the output columns.

Shared by the packer (``batch.pack``) and the compiled loop (``batch_loop``), which read the
same offsets; it imports nothing of either, so neither imports the other.

Each row is declared once, block by block (``Row.block``): a block's width is its record's
field count (``HullValues``, ``IqvGainValues``/``ClGainValues``, ``SensorValues``, the
envelope's ``ENVELOPE_FLOATS``) or a stated count, and its offset the sum of the widths
declared before it, so no offset is written by hand. The offsets are module-level ints,
which numba compiles as constants. The packer writes each block by its offset's name
(``Row.put``, which checks the width; ``Row.put_values`` for many one-value blocks); the loop
reads a record block back as its record (``batch_loop.record_reader``, generated from the
record's fields).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from iqv_controller.cl import ClGainValues
from iqv_controller.iqv import IqvGainValues
from iqv_metrics.evaluation.metrics import LIMIT_SIGNALS, METRIC_LABELS
from iqv_vessel_sim.envelope import ENVELOPE_FLOATS
from iqv_vessel_sim.model import HullValues

#: Sinusoid terms per disturbance axis the kernel takes (more: the engine runs it).
MAX_TERMS = 8
#: Output columns of one run, in order.
METRIC_COLUMNS = tuple(METRIC_LABELS)
LIMIT_COLUMNS = tuple(f"{kind}_{s}" for s in LIMIT_SIGNALS for kind in ("peak", "time_above"))
OUTPUT_COLUMNS = METRIC_COLUMNS + LIMIT_COLUMNS + ("diverged_at",)


class SensorValues(NamedTuple):
    """The sensor model of a run as the loop reads it (the attributes of ``sim.sensors.SensorSpec``
    of the same names; drift_a, drift_q its recursion's a and drive)."""

    position_noise: float  # m
    position_drift: float  # m
    drift_a: float  # 1
    drift_q: float  # m
    heading_noise: float  # rad
    velocity_noise: float  # m/s
    yaw_rate_noise: float  # rad/s
    dropout: float  # probability


class Row:
    """One packed row, declared block by block: each block's offset follows from the widths before it."""

    def __init__(self, what: str) -> None:
        self.what = what
        self.size = 0
        self.widths: dict[int, int] = {}  # offset -> width, in declaration order
        self.names: dict[int, str] = {}
        self.ones: set[int] = set()  # the offsets of the blocks of one value

    def block(self, name: str, width: int = 1) -> int:
        """Declare the next block (``width`` values); its offset."""
        if width < 1:
            raise ValueError(f"{self.what} row: block {name} needs a width >= 1, got {width}")
        offset = self.size
        self.widths[offset], self.names[offset] = width, name
        if width == 1:
            self.ones.add(offset)
        self.size += width
        return offset

    def put(self, row: NDArray[np.float64] | NDArray[np.int64], offset: int, values: float | Sequence[float]) -> None:
        """row[offset:] = values, the block declared at ``offset`` (a scalar block takes one value; a wider
        one up to its width, the rest left as they are)."""
        width = self.widths.get(offset)
        if width is None:
            raise ValueError(f"{self.what} row: no block starts at {offset}")
        if not isinstance(values, tuple | list | np.ndarray):  # one value (a float, an int, a bool)
            if width != 1:
                raise ValueError(f"{self.what} row: block {self.names[offset]} holds {width} values, got one")
            row[offset] = values
            return
        if len(values) > width:
            raise ValueError(f"{self.what} row: block {self.names[offset]} holds {width} values, got {len(values)}")
        row[offset : offset + len(values)] = values

    def put_values(self, row: NDArray[np.float64] | NDArray[np.int64], values: Mapping[int, float]) -> None:
        """row[offset] = value for each item, each offset a block of one value (the packer's scalars at once)."""
        if not self.ones.issuperset(values):
            wrong = [f"{self.names.get(o, o)} ({self.widths.get(o, 0)} values)" for o in values if o not in self.ones]
            raise ValueError(f"{self.what} row: not blocks of one value: {', '.join(wrong)}")
        for offset, value in values.items():
            row[offset] = value

    def span(self, offset: int) -> list[int]:
        """The positions of the block declared at ``offset``."""
        return list(range(offset, offset + self.widths[offset]))


# --- the packed layout of one run: floats -------------------------------------------------
FLOATS = Row("float")
F_PLANT = FLOATS.block("plant", len(HullValues._fields))  # the plant's VesselParams.packed
F_NOMINAL = FLOATS.block("nominal", len(HullValues._fields))  # the controller's nominal model, packed
#: IqvGains.packed, or ClGains.packed in its first slots
F_GAINS = FLOATS.block("gains", max(len(IqvGainValues._fields), len(ClGainValues._fields)))
PATH_FLOATS = 6  # room for the path's parameters (path_parameters; at most 5 today)
F_PATH = FLOATS.block("path", PATH_FLOATS)
F_BIAS = FLOATS.block("bias", 3)  # disturbance biases f_u, f_v, f_r (N, N, N m)
F_TAU_U_PLANT = FLOATS.block("tau_u_plant")  # the plant's thrust box (N), plant_saturation
F_TAU_R_PLANT = FLOATS.block("tau_r_plant")  # (N m)
F_U_MAX = FLOATS.block("u_max")  # the limit report's limits (m/s, m/s, N, N m)
F_V_MAX = FLOATS.block("v_max")
F_TAU_U_MAX = FLOATS.block("tau_u_max")
F_TAU_R_MAX = FLOATS.block("tau_r_max")
F_VX = FLOATS.block("V_x")  # the current (m/s)
F_VY = FLOATS.block("V_y")
F_DT = FLOATS.block("dt")  # the plant step (s)
F_Y23 = FLOATS.block("Y23")  # the IQV controller's constants (kernel_arguments)
F_N1 = FLOATS.block("N1")
F_N3 = FLOATS.block("N3")  # IQV and CL
F_W_RATIO = FLOATS.block("w_ratio")
F_L_E = FLOATS.block("l_e")  # CL's hand position (m)
F_START = FLOATS.block("start", 6)  # x, y, psi, u, v, r
#: the set the controller saturates onto (iqv_vessel_sim.envelope, packed)
F_ENVELOPE = FLOATS.block("envelope", ENVELOPE_FLOATS)
# the loop's imperfections (iqv_vessel_sim.sim.sensors)
F_SENSORS = FLOATS.block("sensors", len(SensorValues._fields))
F_DEADBAND = FLOATS.block("deadband", 2)  # the wrench's dead zone (N, N m)
F_AFTER = FLOATS.block("after")  # metrics.after (s): the metrics score the samples from this time on
N_FLOAT = FLOATS.size
# --- ints -----------------------------------------------------------------------------------
INTS = Row("int")
I_CTRL = INTS.block("controller")  # CTRL_IQV or CTRL_CL
I_MODE = INTS.block("mode")  # the IQV gamma mode (kernel_arguments)
I_LIMITS = INTS.block("has_limits")
I_ACT_FIRST = INTS.block("act_first")
I_ZERO_INIT = INTS.block("zero_init")
I_DEGREES = INTS.block("degrees")
I_PLANT_SAT = INTS.block("plant_saturation")
I_PATH = INTS.block("path")  # the path's code (trajectories.ANALYTIC_PATHS)
I_STEPS = INTS.block("steps")
I_WATER = INTS.block("water")  # the controller reads the velocity relative to the water
I_TERMS = INTS.block("terms", 3)  # the sinusoid terms per axis
I_COUPLING = INTS.block("coupling")  # COUPLING_SAMPLED or COUPLING_CONTINUOUS
# the loop's imperfections: a sensor model (0/1), its seed, the latency L and the control period m, in plant steps
I_SENSING = INTS.block("sensing")
I_SEED = INTS.block("seed")
I_LATENCY = INTS.block("latency")
I_CTRL_STEPS = INTS.block("control_steps")
N_INT = INTS.size
CTRL_IQV, CTRL_CL = 0, 1
COUPLING_SAMPLED, COUPLING_CONTINUOUS = 0, 1
# --- the batch's tables of time-only signals (batch.time_tables) ---------------------------
#: The reference at one instant as the laws read it: the path's position and first two derivatives
#: (x_d, y_d, x_d', y_d', x_d'', y_d'') and eq. (16)'s psi_d, u_d, u_d', r_d, r_d' (reference_values).
REFERENCE_COLUMNS = ("x_d", "y_d", "x1_d", "y1_d", "x2_d", "y2_d", "psi_d", "u_d", "u_d_dot", "r_d", "r_d_dot")
R_PSI_D = REFERENCE_COLUMNS.index("psi_d")
N_REFERENCE = len(REFERENCE_COLUMNS)
