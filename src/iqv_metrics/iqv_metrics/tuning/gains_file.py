"""The tuned gains as a controller_node params file, and reading one back."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from iqv_controller.factory import gains_block, gains_from_file
from iqv_metrics.tuning.spec import TuningSpec
from iqv_vessel_sim.config_paths import portable_name, resolve_config_file
from iqv_vessel_sim.validation import load_yaml_mapping

# --------------------------------------------------------------------------- the gains file
NODE_NAME = "iqv_controller"
#: Controller-block keys that are controller_node parameters of the same name.
NODE_OPTION_PARAMS = (
    "W",
    "anti_windup",
    "saturation",
    "sampled_order",
    "integral_init",
    "measured_velocity",
    "error_rotation",
)


def _flow(gains: Mapping[str, float]) -> str:
    return "{" + ", ".join(f"{k}: {float(v)!r}" for k, v in gains.items()) + "}"


#: The paper's gain sets, in config/gains (their one home): IQV eqs. (69) SIRENE and (70) Kambara, CL eqs.
#: (78) SIRENE and (79) Kambara.
PAPER_GAINS_FILES = ("sirene_iqv_eq69.yaml", "kambara_iqv_eq70.yaml", "sirene_cl_eq78.yaml", "kambara_cl_eq79.yaml")


def baseline_label(controller_type: str, gains: Mapping[str, Any]) -> str:
    """ "the paper's gains" when the baseline is one of the paper's gain sets (PAPER_GAINS_FILES; a gain
    not given is the gain block's default), else "the baseline gains" (a tuning may compare with any set)."""
    defaults = {f.name: float(f.default) for f in gains_block(controller_type).fields if f.kind == "number"}
    if not all(k in defaults and isinstance(v, (int, float)) for k, v in gains.items()):
        return "the baseline gains"
    given = {**defaults, **{k: float(v) for k, v in gains.items()}}
    for name in PAPER_GAINS_FILES:
        try:
            paper = gains_from_file(name, controller_type, None, "the paper's gains")
        except ValueError:  # the other controller type's (or a copy without config/gains)
            continue
        if {**defaults, **{k: float(v) for k, v in paper.items()}} == given:
            return "the paper's gains"
    return "the baseline gains"


def _vessel_name(spec: TuningSpec, name: str) -> str:
    """The vessel file as a params file can name it from anywhere: package://... for a shipped vessel,
    else its absolute path (``config_paths.portable_name``); the name as given if it cannot be found."""
    try:
        return portable_name(resolve_config_file(name, "vessels", spec.path.parent), "vessels")
    except ValueError:
        return name


def gains_file_text(spec: TuningSpec, gains: Mapping[str, float], header: Sequence[str] = ()) -> str:
    """DIR/gains.yaml: the controller node's params file, whose gains line is a scenario's controller.gains."""
    base = spec.base
    vessel = base["vessel"] if isinstance(base["vessel"], dict) else {"file": base["vessel"]}
    params: list[tuple[str, Any]] = [
        ("vessel_file", _vessel_name(spec, str(vessel["file"]))),
        ("controller_type", spec.controller_type),
    ]
    for key in NODE_OPTION_PARAMS:
        if key in spec.options:
            params.append((key, spec.options[key]))
    if vessel.get("overrides"):
        params.append(("vessel_overrides", yaml.safe_dump(vessel["overrides"], default_flow_style=True).strip()))
    if vessel.get("damping_model", "full") != "full":
        params.append(("damping_model", vessel["damping_model"]))
    # the controller's period: the boat's control_period (the tuning's conditions) when it has one, else dt
    params.append(("sample_period", float(base.get("control_period") or base["dt"])))
    lines = [f"# {h}" for h in header]
    lines += [
        "# As the controller node's parameters:",
        "#   controller_node --ros-args --params-file gains.yaml",
        "# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.",
        "#   iqv-offline SCENARIO.yaml --set controller.type="
        + spec.controller_type
        + " --set controller.gains=gains.yaml",
        f"{NODE_NAME}:",
        "  ros__parameters:",
    ]
    for key, value in params:
        lines.append(
            f"    {key}: {yaml.safe_dump(value, default_flow_style=True).strip().removesuffix(chr(10) + '...').strip()}"
        )
    lines.append(f"    gains: {_flow(gains)}")
    return "\n".join(lines) + "\n"


def read_gains_file(path: str | Path) -> tuple[str, dict[str, float]]:
    """(controller type, gains) of a gains file written by iqv-tune."""
    data = load_yaml_mapping(Path(path))
    try:
        params = data[NODE_NAME]["ros__parameters"]
        return str(params["controller_type"]), {str(k): float(v) for k, v in params["gains"].items()}
    except (KeyError, TypeError) as exc:
        raise ValueError(
            f"{path}: expected {NODE_NAME}.ros__parameters with controller_type and gains ({exc})"
        ) from None
