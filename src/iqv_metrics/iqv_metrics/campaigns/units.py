"""What a campaign column measures and in which unit, read from where each is declared.

- a metric column (``RMS_e``, ``MIAC_tu``, ...): ``evaluation.metrics.METRIC_LABELS``;
- a limit column (``peak_tau_u``, ``time_above_u``): the unit of the vessel limit it is
  checked against (``iqv_vessel_sim.model.VESSEL_LIMITS``), seconds for the time above;
- a factor that sets a scenario key (a grid key such as ``controller.W`` or a random
  ``value`` factor such as ``controller.gains.k_x``): the ``unit`` of that key's schema
  field (``iqv_vessel_sim.schema.Field``), found by walking the scenario's blocks;
- the special random factors of ``campaigns.spec``: ``start_pose.x/y/psi`` take the units
  of the scenario's ``start_pose`` field, ``current.speed`` that of ``current.V_x``,
  ``current.direction`` is an angle (rad, NED: 0 = flowing north); ``plant_scale.P`` and
  ``disturbance.scale`` are ratios (the plant's parameter over the vessel file's, the
  disturbance over the base scenario's).

A factor whose values are labels (``scenario``, a grid factor of named mappings such as
``controller: {iqv: ..., cl: ...}``) is a category and has no unit.
"""

from __future__ import annotations

from iqv_controller.cl import CL_GAINS
from iqv_controller.factory import CONTROLLER_OPTIONS
from iqv_controller.iqv import IQV_GAINS
from iqv_metrics.evaluation.metrics import METRIC_LABELS
from iqv_metrics.scenario import SCENARIO
from iqv_trajectory.trajectories import CIRCLE, CYCLOID, FIGURE_EIGHT, LINEAR
from iqv_vessel_sim.current import CURRENT
from iqv_vessel_sim.model import VESSEL, VESSEL_LIMITS
from iqv_vessel_sim.schema import Block

#: The blocks that a scenario key's first parts name but whose own loader checks them
#: (the scenario block declares them as opaque mappings); the union of their fields.
NESTED_BLOCKS: dict[str, tuple[Block, ...]] = {
    "controller": (CONTROLLER_OPTIONS,),
    "controller.gains": (IQV_GAINS, CL_GAINS),
    "current": (CURRENT,),
    "vessel": (VESSEL,),
    "trajectory": (LINEAR, CYCLOID, CIRCLE, FIGURE_EIGHT),
}
#: The components of the scenario's ``start_pose`` vector, in order.
POSE_COMPONENTS = ("x", "y", "psi")
#: What the ratio factors are a ratio of (their "unit").
RATIOS = {"plant_scale": "plant / vessel file", "disturbance.scale": "x base scenario"}
#: Units written for a dimensionless quantity in the schema.
DIMENSIONLESS = ("1", "-")


def scenario_key_unit(key: str) -> str | None:
    """The schema unit of a dotted scenario key ("" for a dimensionless one), None when no field declares it."""
    parts = key.split(".")
    blocks: tuple[Block, ...] = (SCENARIO,)
    for i, part in enumerate(parts):
        prefix = ".".join(parts[: i + 1])
        last = i == len(parts) - 1
        found = [b[part] for b in blocks if part in b]
        if prefix in NESTED_BLOCKS and not last:
            blocks = NESTED_BLOCKS[prefix]
            continue
        if not found:
            return None
        field = found[0]
        if last:
            if field.kind not in ("number", "integer"):
                return None  # a choice, a vector, a block: no single unit
            return "" if field.unit in DIMENSIONLESS else field.unit
        if field.block is None:
            return None
        blocks = (field.block,)
    return None


def factor_unit(column: str) -> str | None:
    """The unit of a factor column ("" dimensionless, None unknown or a category)."""
    head, _, tail = column.partition(".")
    if head == "plant_scale" and tail:
        return RATIOS["plant_scale"]
    if column in RATIOS:
        return RATIOS[column]
    if head == "start_pose" and tail in POSE_COMPONENTS:
        units = [u.strip() for u in SCENARIO["start_pose"].unit.split(",")]
        return units[POSE_COMPONENTS.index(tail)]
    if column == "current.speed":
        return CURRENT["V_x"].unit
    if column == "current.direction":
        return "rad"  # campaigns.spec draws it in rad, NED: 0 = flowing north (x), pi/2 = east (y)
    return scenario_key_unit(column)


def factor_label(column: str) -> str:
    """An axis label for a factor: its column name and unit, e.g. 'start_pose.x (m)'."""
    unit = factor_unit(column)
    if unit is None:
        return column
    return f"{column} ({unit or '-'})"


def metric_label(column: str) -> str:
    """A metric or limit column in words with its unit, e.g. 'RMS ||e|| (m)'."""
    if column in METRIC_LABELS:
        kind, sym, unit = METRIC_LABELS[column]
        return f"{kind} {sym} ({unit})"
    if column.startswith("peak_"):
        signal = column[len("peak_") :]
        return f"peak |{signal}| ({VESSEL_LIMITS[signal + '_max'].unit})"
    if column.startswith("time_above_"):
        return f"time above {column[len('time_above_') :]} limit (s)"
    return column


def metric_unit(column: str) -> str:
    """The unit of a metric or limit column alone ("" when unknown)."""
    if column in METRIC_LABELS:
        return METRIC_LABELS[column][2]
    if column.startswith("peak_"):
        return VESSEL_LIMITS[column[len("peak_") :] + "_max"].unit
    if column.startswith("time_above_"):
        return "s"
    return ""
