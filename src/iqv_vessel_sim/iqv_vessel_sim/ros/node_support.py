"""Shared helpers of the node set: QoS profiles, parameter declaration from schema blocks, the vessel
and frames of the declared parameters, the node main loop (run_node), the destruction of a node that
refuses to start (set_up_or_destroy) and, for nodes that must close a file first, SIGINT/SIGTERM
collection.

Every parameter is a field of its node's block (iqv_vessel_sim.schema; the blocks: the
``node_parameters`` modules and ``sim.sim_parameters``), declared by ``declare_block`` with a
``ParameterDescriptor`` whose description ends with its unit, with a range where one applies
(rclpy then refuses out-of-range values, at start-up and at run time) and read-only unless the
field is ``runtime``; the field then checks the value as it checks a file's. Structured blocks
(trajectory, disturbance, vessel overrides) are YAML strings, validated by the pure loaders. A
parameter file that sets a parameter the node does not declare is an error (a typo must not be
ignored).
"""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from iqv_vessel_sim import frames
from iqv_vessel_sim.commander import CommanderPolicy, Endpoint, fully_qualified
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.node_parameters import ODOMETRY_RELIABILITY
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import load_yaml_mapping, parse_yaml
from iqv_vessel_sim.vessel_setup import vessel_setup


def _declare(
    node: Node,
    name: str,
    default: Any,
    description: str,
    unit: str = "",
    *,
    read_only: bool = False,
    minimum: float | int | None = None,
    maximum: float | int | None = None,
    choices: Sequence[str] | None = None,
) -> Any:
    """Declare one parameter and return its value (the override from a params file, or the default).

    ``unit`` is appended to the description ("(s)"); ``minimum``/``maximum``
    become a floating-point or integer range; ``choices`` are listed in the
    description and checked here.
    """
    text = description
    if unit:
        text += f" [{unit}]"
    if choices:
        text += f" One of: {', '.join(choices)}."
    desc = ParameterDescriptor(name=name, description=text, read_only=read_only)
    if minimum is not None or maximum is not None:
        lo = minimum if minimum is not None else (-1e308 if isinstance(default, float) else -(2**62))
        hi = maximum if maximum is not None else (1e308 if isinstance(default, float) else 2**62)
        if isinstance(default, bool):
            raise TypeError(f"{name}: a bool parameter has no range")
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        desc.additional_constraints = f"{lo} <= {name} <= {hi}"
    try:
        value = node.declare_parameter(name, default, desc).value
    except ParameterException as exc:  # out of range, wrong type (rclpy's message)
        raise ValueError(f"parameter '{name}': {exc}") from None
    if choices is not None and value not in choices:
        raise ValueError(f"parameter '{name}': expected one of {', '.join(choices)}, got {value!r}")
    return value


def declare_field(
    node: Node, spec: Field, name: str | None = None, *, read_only: bool = True, default: Any = None
) -> Any:
    """Declare one field of a configuration block (iqv_vessel_sim.schema) as a parameter and return its value.

    The descriptor takes the field's description, unit, range and choices; the value is then checked by the
    field itself, so a parameter file and a scenario file obey one rule (an exclusive minimum included).
    ``default``: the parameter's default instead of the field's (e.g. from a gains file; None: the field's).
    """
    name = name or spec.name
    if spec.kind in ("block", "list"):
        raise TypeError(f"{name}: a {spec.kind} field is not one parameter")
    if default is None:
        default = spec.default
    if spec.kind == "number":
        default = float(default)
    elif spec.kind == "vector":  # a double-array parameter (a vector's word alternatives are not offered)
        default = [float(v) for v in default]
    elif spec.kind == "strings":  # a string-array parameter; empty: its type alone (rclpy has no empty default)
        default = [str(v) for v in default] or Parameter.Type.STRING_ARRAY
    text = spec.description
    if spec.exclusive_minimum and spec.minimum is not None:
        text += f" Must be > {spec.minimum:g}."
    numeric = spec.kind in ("number", "integer")
    value = _declare(
        node,
        name,
        default,
        text,
        spec.unit if spec.unit not in ("", "1") else "",
        read_only=read_only,
        minimum=spec.minimum if numeric else None,
        maximum=spec.maximum if numeric else None,
        choices=spec.choices if spec.kind == "choice" else None,
    )
    if spec.kind == "strings" and value is None:
        value = ()  # declared by its type alone and not set
    try:
        return spec.validate(value, name)
    except ValueError as exc:
        raise parameter_error(exc) from None


def declare_block(node: Node, block: Block, defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Declare every field of a node's parameter block, in its order; {name: checked value}.

    Read-only unless the field is ``runtime``; ``defaults``: a parameter's default instead of its
    field's (None or absent: the field's)."""
    defaults = defaults or {}
    return {f.name: declare_field(node, f, read_only=not f.runtime, default=defaults.get(f.name)) for f in block.fields}


def yaml_block(name: str, text: str) -> Any:
    """Parse a YAML-string parameter ('' is None) with the configuration files' loader and limits."""
    if not text.strip():
        return None
    return parse_yaml(text, f"parameter '{name}'")


def read_params_file(path: str | Path) -> dict[str, Any]:
    """A ``--params-file`` read by the configuration files' loader (its size, nesting and alias
    limits; no recursive alias, no duplicate key), before rcl parses it: a hostile file is refused
    in milliseconds, naming the file. The layout is rcl's: node name (or namespace levels) ->
    ``ros__parameters`` -> a mapping of parameters."""
    data = load_yaml_mapping(path)
    found = _check_params_layout(data, str(path))
    if not found:
        raise ValueError(f"{path}: no ros__parameters mapping (expected <node>: {{ros__parameters: {{...}}}})")
    return data


def _check_params_layout(data: dict[Any, Any], where: str) -> int:
    """The number of ros__parameters blocks under ``data``; ValueError for a node level that is not a mapping."""
    found = 0
    for key, value in data.items():
        name = f"{where}: {key}"
        if not isinstance(key, str):
            raise ValueError(f"{name}: expected a node name or namespace (a string), got {type(key).__name__}")
        if not isinstance(value, dict):
            what = "the parameters" if key == "ros__parameters" else "a node's or namespace's entries"
            raise ValueError(f"{name}: expected a mapping of {what}, got {type(value).__name__}")
        found += 1 if key == "ros__parameters" else _check_params_layout(value, name)
    return found


def ros_argument_values(argv: Sequence[str], flags: tuple[str, ...]) -> list[str]:
    """The value after each of ``flags`` among the ROS arguments of ``argv`` (from ``--ros-args`` to ``--`` or
    the end), in order."""
    values, in_ros_args = [], False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg in flags and i + 1 < len(argv):
            values.append(argv[i + 1])
    return values


def params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` arguments among the ROS arguments of ``argv``."""
    return ros_argument_values(argv, ("--params-file",))


def check_no_unknown_parameters(node: Node) -> None:
    """Refuse parameter overrides (params file, -p) that the node did not declare."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(n for n in overrides if not node.has_parameter(n))
    if unknown:
        raise ValueError(
            f"parameter '{unknown[0]}': not a parameter of {node.get_name()} (unknown: {', '.join(unknown)})"
        )


def set_up_or_destroy(node: Node, set_up: Callable[[], None]) -> None:
    """Run a node constructor's body (``set_up``, after ``Node.__init__``); if it raises, destroy the node
    and re-raise.

    ``Node.__init__`` has started the parameter services before the parameters are checked. A node that
    refuses them and stays, kept alive by the refusal's traceback, is a participant that no executor spins:
    a ``set_parameters`` call meant for the node of that name started next on the domain goes to it, and is
    never answered.
    """
    try:
        set_up()
    except BaseException:
        node.destroy_node()
        # a lifecycle node's state machine holds the node's handle: the node leaves the graph with it
        machine = getattr(node, "_state_machine", None)
        if machine is not None:
            machine.destroy_when_not_in_use()
        raise


def parameter_error(exc: Exception) -> ValueError:
    """'name: what' from a pure validator -> "parameter 'name': what" (names the parameter)."""
    text = str(exc)
    name, sep, rest = text.partition(": ")
    if sep and " " not in name:
        return ValueError(f"parameter '{name}': {rest}")
    return ValueError(f"parameter error: {text}")


def check_parameter_overrides(args: Sequence[str]) -> None:
    """Refuse ``-p name:=value`` overrides that rcl cannot parse, naming the parameter (before rclpy.init).

    rcl reads a ``-p`` value as a YAML scalar or a list of scalars; a YAML mapping
    such as ``-p "trajectory:={type: circle, radius: 5.0}"`` makes rclpy.init fail
    with "Unknown YAML event". Structured blocks are YAML *strings*: quote the
    mapping once more, ``-p 'trajectory:="{type: circle, radius: 5.0}"'``, or use
    ``--params-file``.
    """
    for rule in ros_argument_values(args, ("-p", "--param")):
        name, sep, text = rule.partition(":=")
        if not sep:
            raise ValueError(f"-p {rule}: expected name:=value")
        try:
            value = parse_yaml(text, f"-p {name}")
        except ValueError:
            continue  # rcl reports it
        if isinstance(value, dict) or (isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value)):
            raise ValueError(
                f"parameter '{name}': -p {rule}: a -p value must be a YAML scalar or a list of scalars; pass "
                f"a YAML block as a string, quoted once more: -p '{name}:=\"{text}\"' (or in --params-file)"
            )


def _enclave(argv: Sequence[str]) -> str:
    """The enclave rcl will look up: ``--enclave``/``-e`` of the ROS arguments, else the override, else '/'."""
    given = ros_argument_values(argv, ("--enclave", "-e"))
    return given[0] if given else os.environ.get("ROS_SECURITY_ENCLAVE_OVERRIDE") or "/"


def security_settings(argv: Sequence[str]) -> str:
    """The security environment in one phrase, for error messages."""
    return (
        f"ROS_SECURITY_ENABLE={os.environ.get('ROS_SECURITY_ENABLE', '')!r}, ROS_SECURITY_STRATEGY="
        f"{os.environ.get('ROS_SECURITY_STRATEGY', 'Permissive')!r}, ROS_SECURITY_KEYSTORE="
        f"{os.environ.get('ROS_SECURITY_KEYSTORE', '')!r}, enclave {_enclave(argv)!r}"
    )


def _init(args: Sequence[str] | None, **kwargs: Any) -> None:
    """rclpy.init after check_parameter_overrides; every rcl error comes back as a one-line ValueError.

    A security set-up that rcl refuses (ROS_SECURITY_ENABLE=true with the Enforce strategy and
    a keystore or enclave that does not exist, unreadable certificates, ...) is named with the
    security settings in force, not as rclpy's traceback.
    """
    from rclpy._rclpy_pybind11 import RCLError

    argv = list(args) if args is not None else list(sys.argv)
    check_parameter_overrides(argv)
    for path in params_files(argv):
        read_params_file(path)
    try:
        rclpy.init(args=argv, **kwargs)
    except RCLError as exc:
        text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        text = text.split(", at /", 1)[0].rstrip(".")  # without rcl's source location
        if "parameter override rule" in text or "parse" in text.lower():
            raise ValueError(f"command line: {text}") from None
        if "security" in text.lower():
            raise ValueError(f"security: {text} ({security_settings(argv)}; see docs/security.md)") from None
        raise ValueError(f"rcl: {text}") from None
    unsecured = _unsecured_enclave(argv)
    if unsecured:
        rclpy.logging.get_logger("security").warning(
            f"ROS_SECURITY_ENABLE is true but {unsecured} does not exist: running WITHOUT security (strategy "
            "Permissive); set ROS_SECURITY_STRATEGY=Enforce to refuse to start instead"
        )


def _unsecured_enclave(argv: Sequence[str]) -> str:
    """The enclave directory that is missing when security is on with the Permissive strategy (rcl then
    runs the node without security), else ''."""
    if os.environ.get("ROS_SECURITY_ENABLE") != "true" or os.environ.get("ROS_SECURITY_STRATEGY") == "Enforce":
        return ""
    keystore = os.environ.get("ROS_SECURITY_KEYSTORE", "")
    path = os.path.join(keystore, "enclaves", _enclave(argv).lstrip("/"))
    return "" if keystore and os.path.isdir(path) else f"the enclave directory {path!r}"


def init_collecting_stop_signals(args: Sequence[str] | None = None) -> list[str]:
    """rclpy.init without rclpy's signal handlers, for nodes that must finish a file before exiting.

    SIGINT and SIGTERM append their name to the returned list and nothing else:
    the caller's spin loop watches the list, stops, and closes what it writes.
    """
    from rclpy.signals import SignalHandlerOptions

    try:
        _init(args, signal_handler_options=SignalHandlerOptions.NO)
    except ValueError as exc:
        rclpy.logging.get_logger("iqv").fatal(f"cannot start: {exc}")
        raise SystemExit(1) from None
    stop_reasons: list[str] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stop_reasons.append(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop_reasons


def ignore_further_stop_signals() -> None:
    """After the spin of a node that collects its stop signals: SIGINT and SIGTERM ignored to the end.

    Its handler is a Python function, which the interpreter resets to the default (terminate) while it
    finalises; Ctrl-C in a terminal reaches every process of ros2 launch's group and ros2 launch sends
    one more, and that second SIGINT, arriving then, killed a recorder that had closed its file cleanly
    (exit -2, "process has died"). An ignored signal stays ignored through finalisation.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


#: Seconds a stopping node's clean-up (destroy, rclpy shutdown, the DDS participant's end) may take before it
#: counts as hung: then every thread's stack goes to stderr and the process exits 1. Under ros2 launch
#: a hung clean-up otherwise waits for the SIGKILL (SIGINT, SIGTERM 5 s later, SIGKILL 5 s after
#: that), since rclpy's SIGTERM handler only shuts a context down, and leaves no trace of where it hung.
CLEANUP_WATCHDOG_S = 8.0

_INTERRUPTED: list[int] = []  # the SIGINTs this process has received (run_node's handler)


def _interrupt(signum: int, frame: object) -> None:
    """SIGINT: remembered, then the usual KeyboardInterrupt."""
    _INTERRUPTED.append(signum)
    raise KeyboardInterrupt


def run_node(make_node: Callable[[], Node], logger_name: str, args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin a SingleThreadedExecutor until SIGINT; exit code.

    0 on a clean stop (SIGINT or shutdown), 1 when the node cannot start
    (bad parameter: the message names it; rcl refused to initialise, e.g. a
    security enclave missing from the keystore: one line naming it), 2 on an
    unexpected error. A node
    with a ``run_stats()`` method (name -> value) has them logged on the way out. A clean-up that
    has not ended CLEANUP_WATCHDOG_S after the stop dumps every thread's stack and exits 1.
    """
    # A process started in the background of a non-interactive shell inherits SIGINT ignored;
    # the node set is stopped with SIGINT, so take it back before rclpy installs its handler.
    signal.signal(signal.SIGINT, _interrupt)
    try:
        _init(args)
    except ValueError as exc:
        rclpy.logging.get_logger(logger_name).fatal(f"cannot start: {exc}")
        return 1
    except KeyboardInterrupt:
        try_shutdown_quietly()
        return 0
    node: Node | None = None
    executor: SingleThreadedExecutor | None = None
    code = 0
    try:
        try:
            node = make_node()
            check_no_unknown_parameters(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0
        except Exception as exc:
            unsecured = _unsecured_enclave(list(args) if args is not None else sys.argv)
            hint = (
                (
                    f" (security is on but {unsecured} does not exist: rcl's fallback to running without "
                    "security can leave an unusable context; create the enclave or use ROS_SECURITY_STRATEGY="
                    "Enforce)"
                )
                if unsecured and "context" in str(exc)
                else ""
            )
            rclpy.logging.get_logger(logger_name).fatal(f"cannot start: {str(exc).split(', at /', 1)[0]}{hint}")
            return 1
        try:
            # SIGINT can arrive between the node's construction and the spin: a clean stop too.
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            settle_start_up_objects()
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception as exc:
            if rclpy.ok() and not _INTERRUPTED:
                rclpy.logging.get_logger(logger_name).fatal(f"stopped by an unexpected error: {exc!r}")
                code = 2
            # else: SIGINT arrived while a callback was inside rclpy (pybind turns the KeyboardInterrupt
            # raised there into "Unable to convert call argument", and the context may still be up),
            # or shut the context down while a callback was publishing: a clean stop either way
    finally:
        # Stopping: a further SIGINT must not break the clean-up with a KeyboardInterrupt (Ctrl-C in a
        # terminal reaches every process of ros2 launch's group, and ros2 launch then sends one more).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        faulthandler.dump_traceback_later(CLEANUP_WATCHDOG_S, exit=True)  # a C thread: fires without the GIL
        if node is not None:
            run_stats = getattr(node, "run_stats", None)
            if run_stats is not None:
                # After SIGINT the context is shut down: log through a child logger with no /rosout publisher.
                shutdown_log = rclpy.logging.get_logger(node.get_logger().name + ".shutdown")
                try:
                    shutdown_log.info("stopping: " + ", ".join(f"{k} {v}" for k, v in run_stats().items()))
                except Exception as exc:
                    shutdown_log.error(f"shutdown: {exc!r}")
            node.destroy_node()
        try_shutdown_quietly()
        # The DDS participant goes with the last reference to the context: drop the node's and the
        # executor's here, inside the watched clean-up, rather than at the interpreter's exit.
        node = executor = None
        gc.unfreeze()  # the node was built before settle_start_up_objects froze it
        gc.collect()
        faulthandler.cancel_dump_traceback_later()
    return code


def settle_start_up_objects() -> None:
    """Collect once, then move every object alive now out of the garbage collector's reach (gc.freeze).

    Called when a node is built, just before it spins. The interpreter's, the imports' and the node's own
    objects then never pass through a collection again, and a full collection during the run scans only
    what the run allocated. Measured in a lockstep run (load ~2.3, 2 cores): a full collection in the
    controller 54 ms -> 2 ms, in the trajectory 66-84 ms -> 0.3-0.7 ms, in the simulator 48 ms -> 0.07 ms;
    each of those was a callback held up. ``gc.unfreeze`` gives the objects back (run_node's clean-up)."""
    gc.collect()
    gc.freeze()


def try_shutdown_quietly() -> None:
    """rclpy.try_shutdown, tolerating a SIGINT that shut the context down in between.

    rclpy checks that the context is still up and then shuts it down; its signal
    handler can do the same between the two, and rcl then raises "rcl_shutdown
    already called". That is a clean stop, not an error (exit 0, no traceback).
    """
    try:
        rclpy.try_shutdown()
    except Exception as exc:  # rclpy's RCLError
        if "already called" not in str(exc):
            raise


#: The reason a run-time change of use_sim_time is refused (lock_time_base).
TIME_BASE_REFUSAL = (
    "use_sim_time: the node's time base cannot change at run time (restart the node with the other value)"
)


def lock_time_base(node: Node) -> bool:
    """Refuse run-time changes of ``use_sim_time`` (set_parameters answers TIME_BASE_REFUSAL); its value.

    Flipping it under a running node swaps the clock its stamps, timeouts and
    windows are measured on (sim time <-> system time: decades apart), so a node
    that accepted it would go on with a time base that matches nothing. Setting
    the value it already has is accepted.
    """
    value = bool(node.get_parameter("use_sim_time").value)

    def check(params: list[Any]) -> SetParametersResult:
        for p in params:
            if p.name == "use_sim_time" and p.value != value:
                return SetParametersResult(successful=False, reason=TIME_BASE_REFUSAL)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)
    return value


def guard_clock_subscription(node: Node, on_message: Callable[[bool], None] | None = None) -> bool:
    """Make the node's /clock subscription (use_sim_time) survive a message with a negative time.

    rclpy's TimeSource converts every /clock message with ``Time.from_msg``, which
    raises on a negative ``sec`` inside the executor and so stops the node; rclpy
    offers no hook, so the subscription's callback is wrapped: an unusable message
    is dropped (the clock keeps its time), ``on_message(False)`` is called, a usable
    one goes on to rclpy and ``on_message(True)``. Returns False when the node has no
    /clock subscription (use_sim_time off).
    """
    time_source = getattr(node, "_time_source", None)
    sub = getattr(time_source, "_clock_sub", None)
    if sub is None:
        return False
    inner = sub.callback

    def guarded(msg: Any) -> None:
        if msg.clock.sec < 0 or not 0 <= msg.clock.nanosec < 1_000_000_000:
            if on_message is not None:
                on_message(False)
            return
        inner(msg)
        if on_message is not None:
            on_message(True)

    sub.callback = guarded
    return True


class TakenByHand(CallbackGroup):
    """A callback group the executor never waits on: its entities' messages are taken by the node itself."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


def poll_clock(node: Node, on_message: Callable[[bool], None] | None = None) -> Callable[[], bool] | None:
    """The node's /clock subscription (use_sim_time) taken by hand, never by the executor; the take function.

    A wake-up of the executor costs a wait-set round of Python (~100-300 us of CPU) whatever its
    callback does, and in lockstep /clock comes every step. The subscription stays rclpy's
    TimeSource's own (keep-last 1, best effort, guarded as guard_clock_subscription does), but the
    executor leaves it out of its wait set; the returned function takes the newest message, if one
    came since the last take, and hands it to the TimeSource (the node's clock moves, jump callbacks
    run) and to ``on_message``. It returns whether a message was taken. The node calls it where it
    reads the clock (on an input, on a timer), so the clock is as new there as a callback would have
    made it. None when the node has no /clock subscription (use_sim_time off).
    """
    if not guard_clock_subscription(node, on_message):
        return None
    sub: Any = node._time_source._clock_sub  # set: guard_clock_subscription found it
    # the subscription's QoS-event handlers too: left in the wait set, an event of a subscription that is
    # not there wakes the executor for nothing, at once and again (a busy loop of wait-set rounds)
    sub.callback_group = TakenByHand()
    for handler in sub.event_handlers:
        handler.callback_group = sub.callback_group

    def take() -> bool:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, False)
        except InvalidHandle:  # destroyed on the way out
            return False
        if taken is None:
            return False
        sub.callback(taken[0])
        return True

    return take


def odometry_qos(reliability: str, depth: int = 10) -> QoSProfile:
    """The odometry subscription: 'reliable' (the simulator, lockstep) or 'best_effort' (many INS drivers)."""
    if reliability not in ODOMETRY_RELIABILITY:
        raise ValueError(f"odom_reliability: expected one of {', '.join(ODOMETRY_RELIABILITY)}, got {reliability!r}")
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )


CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def data_qos(depth: int, transient_local: bool = False) -> QoSProfile:
    """Reliable, keep-last ``depth``: the per-step streams, volatile by default.

    Volatile: a subscriber that joins late (``ros2 topic echo``, a viewer, a
    restarted controller) gets the samples from then on, never a backlog of up
    to ``depth`` old ones. The recorders get every step through the start-up
    handshake instead (the simulator and the controller hold their first step
    until the awaited subscriptions have matched: ``wait_for_subscribers``).
    ``transient_local`` is for a latched description whose last samples a late
    joiner needs (the reference windows, the hull outline).
    """
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )


DIAGNOSTICS_QOS = data_qos(10)


def load_vessel_parameters(node: Node, plant_scale: Mapping[str, float] | None = None) -> tuple[VesselParams, str]:
    """(vessel, path) from the declared vessel_file, vessel_overrides and damping_model (reads the file now),
    through the one vessel pipeline (iqv_vessel_sim.vessel_setup); with ``plant_scale`` factors the plant."""
    overrides = yaml_block("vessel_overrides", node.get_parameter("vessel_overrides").value)
    cfg = {
        "file": node.get_parameter("vessel_file").value,
        "overrides": overrides,
        "damping_model": node.get_parameter("damping_model").value,
        "plant_scale": dict(plant_scale) if plant_scale else None,
    }
    try:
        setup = vessel_setup(cfg, where="vessel", overrides_where="vessel_overrides")
    except ValueError as exc:
        raise _vessel_parameter_error(exc) from None
    return setup.plant, str(setup.path)


#: vessel_setup's field names -> the node parameters they come from
_VESSEL_PARAMETER_NAMES = (
    ("vessel.file", "vessel_file"),
    ("vessel.overrides", "vessel_overrides"),
    ("vessel.damping_model", "damping_model"),
    ("vessel.plant_scale.", "plant_scale."),
)


def _vessel_parameter_error(exc: ValueError) -> ValueError:
    """A vessel_setup error naming the node parameter (a file's own errors: vessel_file's)."""
    text = str(exc)
    if text.startswith("vessel_overrides"):
        return ValueError(f"parameter 'vessel_overrides': {text}")
    for field, name in _VESSEL_PARAMETER_NAMES:
        if text.startswith(field):
            key, _, rest = text.partition(": ")
            return ValueError(f"parameter '{name}{key[len(field) :]}': {rest}")
    return ValueError(f"parameter 'vessel_file': {text}")


def frame_ids(p: Mapping[str, Any]) -> tuple[str, str, str]:
    """(convention, world id, body id) of declared FRAME_PARAMETERS values (ids defaulted by the convention)."""
    try:
        world, body = frames.resolve_frame_ids(p["frame_convention"], p["world_frame_id"], p["body_frame_id"])
    except ValueError as exc:
        raise parameter_error(exc) from None
    return p["frame_convention"], world, body


def observe_commanders(node: Node, policy: CommanderPolicy, topic: str) -> None:
    """Feed the command topic's publishers, as the ROS graph shows them, to the one-commander rule
    (iqv_vessel_sim.commander); its changes of mind go to the node's log at INFO."""
    endpoints = [
        Endpoint(fully_qualified(i.node_namespace, i.node_name), bytes(i.endpoint_gid))
        for i in node.get_publishers_info_by_topic(topic)
    ]
    # the look's time on the clock of the messages' reception timestamps (system time)
    for event in policy.observe_graph(endpoints, time.time_ns()):
        if event != policy.reason:
            node.get_logger().info(event)
