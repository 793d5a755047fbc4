"""The batch kernel's packed layout: what one run's float and int rows hold, and the output columns.

Shared by the packer (``batch.pack``) and the compiled loop (``batch_loop``), which read the
same offsets; it imports nothing of either, so neither imports the other.
"""

from __future__ import annotations

from iqv_controller.cl import ClGainValues
from iqv_controller.iqv import IqvGainValues
from iqv_metrics.evaluation.metrics import METRIC_LABELS
from iqv_vessel_sim.envelope import ENVELOPE_FLOATS
from iqv_vessel_sim.model import HullValues

#: Sinusoid terms per disturbance axis the kernel takes (more: the engine runs it).
MAX_TERMS = 8
#: Output columns of one run, in order.
METRIC_COLUMNS = tuple(METRIC_LABELS)
LIMIT_SIGNALS = ("u", "v", "tau_u", "tau_r")
LIMIT_COLUMNS = tuple(f"{kind}_{s}" for s in LIMIT_SIGNALS for kind in ("peak", "time_above"))
OUTPUT_COLUMNS = METRIC_COLUMNS + LIMIT_COLUMNS + ("diverged_at",)

# --- the packed layout of one run: floats -------------------------------------------------
F_PLANT = 0  # the plant's VesselParams.packed (HullValues)
F_NOMINAL = F_PLANT + len(HullValues._fields)  # the controller's nominal model, packed
F_GAINS = F_NOMINAL + len(HullValues._fields)  # IqvGains.packed, or ClGains.packed in its first slots
F_PATH = F_GAINS + max(len(IqvGainValues._fields), len(ClGainValues._fields))  # 6: the path's parameters
F_BIAS = F_PATH + 6  # 3: disturbance biases f_u, f_v, f_r
(
    F_TAU_U_PLANT,
    F_TAU_R_PLANT,
    F_U_MAX,
    F_V_MAX,
    F_TAU_U_MAX,
    F_TAU_R_MAX,
    F_VX,
    F_VY,
    F_DT,
    F_Y23,
    F_N1,
    F_N3,
    F_W_RATIO,
    F_L_E,
) = range(F_BIAS + 3, F_BIAS + 17)
F_START = F_BIAS + 17  # 6: x, y, psi, u, v, r
F_ENVELOPE = F_START + 6  # ENVELOPE_FLOATS: the set the controller saturates onto (iqv_vessel_sim.envelope, packed)
N_FLOAT = F_ENVELOPE + ENVELOPE_FLOATS
# --- ints -----------------------------------------------------------------------------------
(I_CTRL, I_MODE, I_LIMITS, I_ACT_FIRST, I_ZERO_INIT, I_DEGREES, I_PLANT_SAT, I_PATH, I_STEPS, I_WATER, I_TERMS) = range(
    11
)  # I_TERMS: 3 counts
I_COUPLING = 13
# the loop's imperfections (iqv_vessel_sim.sim.sensors): a sensor model (0/1), its seed, the latency L and
# the control period m, in plant steps
I_SENSING, I_SEED, I_LATENCY, I_CTRL_STEPS = 14, 15, 16, 17
N_INT = 18
CTRL_IQV, CTRL_CL = 0, 1
COUPLING_SAMPLED, COUPLING_CONTINUOUS = 0, 1
# --- the loop's imperfections, after the rest of the floats --------------------------------
#: 8: sigma position (m), drift sigma (m), drift a, drift q (m), sigma heading (rad), sigma velocity (m/s),
#: sigma yaw rate (rad/s), dropout probability
F_SENSORS = N_FLOAT
F_DEADBAND = F_SENSORS + 8  # 2: the wrench's dead zone (N, N m)
F_AFTER = F_DEADBAND + 2  # metrics.after (s): the metrics score the samples from this time on
N_FLOAT = F_AFTER + 1
# --- the batch's tables of time-only signals (batch.time_tables) ---------------------------
#: The reference at one instant as the laws read it: the path's position and first two derivatives
#: (x_d, y_d, x_d', y_d', x_d'', y_d'') and eq. (16)'s psi_d, u_d, u_d', r_d, r_d' (reference_values).
REFERENCE_COLUMNS = ("x_d", "y_d", "x1_d", "y1_d", "x2_d", "y2_d", "psi_d", "u_d", "u_d_dot", "r_d", "r_d_dot")
R_PSI_D = REFERENCE_COLUMNS.index("psi_d")
N_REFERENCE = len(REFERENCE_COLUMNS)
