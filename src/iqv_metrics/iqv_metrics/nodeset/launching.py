"""The launch files' side of the node-set description: launch arguments -> ``launch_ros`` Node actions.

The launch files in ``share/iqv_metrics/launch`` call
:func:`generate_nodeset_launch_description`; the nodes, their order and their
parameters come from :mod:`iqv_metrics.nodeset.description`, the same functions
``iqv-experiment`` starts its processes from. Each node gets, in this order
(later wins, as ROS reads parameter files): the scenario's parameters, then the
``<node>_params_file`` given on the command line, then the launch arguments
that name one setting (``use_sim_time``, ``world_frame``, ``body_frame``).

Imports ``launch`` and ``launch_ros`` (a ROS 2 install, or tools/bootstrap.sh's
``.venv/ros2-tools``); nothing else in the packages imports this module.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.launch_context import LaunchContext
from launch.launch_description import LaunchDescription
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from iqv_metrics.nodeset.description import nodeset_parameters, replay_parameters, start_order
from iqv_metrics.nodeset.parameters import write_params_file
from iqv_metrics.nodeset.processes import NODES
from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict, set_dotted
from iqv_vessel_sim.config_paths import resolve_config_file

#: (name, default, description) of the arguments every node-set launch file takes
COMMON_ARGUMENTS = (
    ("namespace", "", "ROS namespace of every node (topics are relative: odom, wrench_cmd, ...)."),
    ("use_sim_time", "", "true/false for every node but the simulator (empty: as the node set has it)."),
    ("frames", "enu", "Frame convention of the topics: enu (REP-105 odom/base_link) or ned (odom_ned/base_link_frd)."),
    ("world_frame", "", "World frame id (empty: the convention's odom / odom_ned)."),
    ("body_frame", "", "Body frame id (empty: the convention's base_link / base_link_frd)."),
)
#: the scenario each mode runs unless told: the demo's, and the example catamaran's (docs/real-vessel.md)
DEFAULT_SCENARIO = {"sim": "kambara_cycloid_var.yaml", "driver": "catamaran_circle.yaml"}
SCENARIO_ARGUMENTS = (
    ("scenario", "", "Scenario file (a name is looked up in config/scenarios)."),
    ("vessel", "", "Vessel file replacing the scenario's (a name is looked up in config/vessels)."),
    ("set", "", "Scenario overrides as iqv-experiment --set takes them, separated by ';' (controller.W=0.1;dt=0.05)."),
    ("duration", "", "Simulated or driven seconds (empty: the scenario's; 0: until stopped)."),
    ("record", "false", "Also start recorder_node, writing the recording argument's file."),
    ("recording", "run.mcap", "MCAP file recorder_node writes (record:=true)."),
    ("overwrite", "false", "Let recorder_node replace an existing recording."),
    ("recorder_params_file", "", "A ros__parameters file for recorder_node, read after the scenario's."),
)
PARAMS_FILE_KEYS = {"sim": ("sim", "trajectory", "controller"), "driver": ("trajectory", "controller", "allocator")}
MODE_ARGUMENTS = {
    "sim": (
        ("pacing", "lockstep", "lockstep (as fast as the loop allows, deterministic) or realtime."),
        ("real_time_factor", "1.0", "Realtime pacing: simulated seconds per wall second."),
    ),
    "driver": (),
    "replay": (
        ("recording", "run.mcap", "The MCAP recording to play back."),
        ("rate", "1.0", "Replay rate factor (2.0 = twice as fast)."),
        ("loop", "false", "Start over at the end."),
        ("wait_for", "", "Topics (comma-separated, e.g. /odom,/tf) that need a subscriber before playing starts."),
    ),
}


def argument_names(mode: str) -> list[str]:
    """Every launch argument of ``mode``'s launch file."""
    return [a[0] for a in _arguments(mode)]


def _arguments(mode: str) -> tuple[tuple[str, str, str], ...]:
    if mode == "replay":
        return COMMON_ARGUMENTS + MODE_ARGUMENTS["replay"]
    files = tuple(
        (f"{key}_params_file", "", f"A ros__parameters file for {NODES[key][1]}, read after the scenario's.")
        for key in PARAMS_FILE_KEYS[mode]
    )
    scenario = [a if a[0] != "scenario" else ("scenario", DEFAULT_SCENARIO[mode], a[2]) for a in SCENARIO_ARGUMENTS]
    return COMMON_ARGUMENTS + tuple(scenario) + MODE_ARGUMENTS[mode] + files


def _bool(name: str, text: str) -> bool:
    if text.lower() in ("true", "1", "yes"):
        return True
    if text.lower() in ("false", "0", "no"):
        return False
    raise ValueError(f"launch argument {name}: expected true or false, got {text!r}")


def _float(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"launch argument {name}: expected a number, got {text!r}") from None


def node_set(mode: str, values: dict[str, str]) -> list[tuple[str, dict[str, Any], list[str]]]:
    """[(node key, parameters, params files)] in start order for the launch arguments ``values``.

    With ``record:=true`` the scenario manifest is written beside the recording
    (``<recording stem>.manifest.json``) for recorder_node to put into the file.
    """
    if mode == "replay":
        rate, loop = _float("rate", values["rate"]), _bool("loop", values["loop"])
        params: dict[str, dict[str, Any]] = {"replay": replay_parameters(values["recording"], rate, loop)}
        waits = [t.strip() for t in values["wait_for"].split(",") if t.strip()]
        if waits:
            params["replay"]["wait_for_topics"] = waits
    else:
        data, base = load_scenario_dict(values["scenario"], [i for i in values["set"].split(";") if i.strip()])
        if values["vessel"]:
            vessel = data.get("vessel")
            data["vessel"] = {**(vessel if isinstance(vessel, dict) else {}), "file": values["vessel"]}
        duration = _float("duration", values["duration"]) if values["duration"] else None
        if duration is not None and duration < 0.0:
            raise ValueError(f"launch argument duration: expected seconds >= 0 (0: until stopped), got {duration}")
        if duration:  # 0 keeps the scenario valid and tells the simulator to run until stopped (below)
            set_dotted(data, "duration", duration)
        scenario = scenario_from_dict(data, base, where=str(values["scenario"]), owned=True)
        record = _bool("record", values["record"])
        recording = Path(values["recording"]).expanduser().resolve()
        recorder = {"output": str(recording), "overwrite": _bool("overwrite", values["overwrite"])}
        if record:  # the scenario manifest goes into the recording, as iqv-experiment's does
            from iqv_metrics.bag.reader import write_manifest_file

            manifest = recording.with_name(recording.stem + ".manifest.json")
            extra = {"scenario_file": values["scenario"], "frame_convention": values["frames"], "launch": mode}
            recorder["manifest_file"] = str(write_manifest_file(manifest, scenario, values["scenario"], extra))
        params = nodeset_parameters(
            scenario,
            base,
            mode=mode,
            pacing=values.get("pacing", "lockstep"),
            real_time_factor=_float("real_time_factor", values.get("real_time_factor", "1.0")),
            convention=values["frames"],
            record=record,
            recorder=recorder if record else None,
            observers=0,
        )
        if duration == 0.0 and "sim" in params:
            params["sim"]["duration"] = 0.0
        if "trajectory" in params:
            params["trajectory"]["publish_path"] = True  # reference_path and reference_marker, for viewers
    use_sim_time = _bool("use_sim_time", values["use_sim_time"]) if values["use_sim_time"] else None
    out = []
    for key in start_order(mode, params):
        p = params[key]
        if use_sim_time is not None and key != "sim":  # given: every node but the simulator (the clock)
            p["use_sim_time"] = use_sim_time
        for arg, name in (("world_frame", "world_frame_id"), ("body_frame", "body_frame_id")):
            if values[arg] and "frame_convention" in p:
                p[name] = values[arg]
        files = [values[f"{key}_params_file"]] if values.get(f"{key}_params_file") else []
        out.append((key, p, [str(resolve_config_file(f, "nodes")) for f in files]))
    return out


def _actions(context: LaunchContext, mode: str) -> list[Any]:
    values = {name: LaunchConfiguration(name).perform(context) for name in argument_names(mode)}
    actions: list[Any] = []
    # each node's parameters as the ros__parameters file iqv-experiment writes (its nodes read the same file),
    # beside the launch's own logs (~/.ros/log/<date-time>/params/)
    try:
        from launch.logging import launch_config

        params_dir = Path(launch_config.log_dir) / "params"
    except (ImportError, AttributeError, TypeError):
        params_dir = Path(tempfile.mkdtemp(prefix="iqv_launch_params_"))
    for key, params, files in node_set(mode, values):
        package, executable, name = NODES[key]
        own = write_params_file(params_dir / f"{name}.yaml", name, params)
        node = Node(
            package=package,
            executable=executable,
            name=name,
            namespace=values["namespace"],
            parameters=[str(own), *files],
            output="screen",
        )
        actions.append(node)
        if key in ("sim", "replay"):  # the run (or the playback) ended: stop the launch
            actions.append(
                RegisterEventHandler(OnProcessExit(target_action=node, on_exit=[EmitEvent(event=Shutdown())]))
            )
    return actions


def generate_nodeset_launch_description(mode: str) -> LaunchDescription:
    """The launch description of ``mode`` (sim, driver or replay): its arguments and its nodes."""
    declared = [DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in _arguments(mode)]
    return LaunchDescription([*declared, OpaqueFunction(function=_actions, kwargs={"mode": mode})])
