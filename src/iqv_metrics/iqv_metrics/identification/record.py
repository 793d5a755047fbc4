"""Manoeuvres on the simulated plant, recorded as a boat's run would be (``iqv-manoeuvre``).

The plan (``manoeuvres.Programme``) drives the plant (``iqv_vessel_sim.sim.plant``, rk3 at
``plant_dt``) open loop, sampled every ``sample_period`` s: at t_k the programme reads the
measured heading and commands tau_k, held until t_k+1. The thrust acts through a first-order
lag of ``lag`` s (the thrusters' T f' = c - f, integrated exactly for the held command); the
measurement has white noise (seeded) and ``latency`` s: the odometry stamped t_k holds the
state of t_k - latency, as a driver that stamps on arrival sends it. What is recorded is what
a boat's recorder has: ``odom`` (the measured pose and twist) and ``wrench_applied`` (the
commanded wrench, which the limits box already bounds), both stamped t_k.

With ``thrusters`` the plan's wrench goes through the vessel file's thrusters as in the simulator's
``plant_thrusters`` (``iqv_vessel_sim.sim.plant.ThrusterPlant``: the allocator of thrust_allocator_node,
each thruster's own lag integrated with the hull, and with ``deadband`` N its dead zone): the run
then also holds each thruster's command (``thrusters/<name>/cmd``, what the allocator publishes,
before the dead zone) and ``wrench_applied`` is the wrench the allocated forces give.

``write_recording`` writes such a run as MCAP with the project's writer
(``iqv_metrics.bag.writer``), the messages serialised by mcap-ros2-support from the same
definitions, so ``iqv-identify`` reads it through the same reader as a recording of the nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_controller.manoeuvres import Programme
from iqv_metrics.bag.writer import QosProfile, Rosbag2McapWriter, message_definition
from iqv_metrics.identification.thrust import THRUSTER_TYPE, thruster_topic
from iqv_vessel_sim import frames
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.sim.plant import Plant, ThrusterPlant

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorModel:
    """White measurement noise (standard deviations) and latency of the recorded odometry."""

    position: float = 0.0  # m, on x and y
    heading: float = 0.0  # rad
    velocity: float = 0.0  # m/s, on u and v
    yaw_rate: float = 0.0  # rad/s
    latency: float = 0.0  # s
    seed: int = 0


@dataclass(frozen=True)
class SimulatedRun:
    """t (s); measured eta, nu as recorded; tau (N, N m) commanded over [t_k, t_k+1); true eta, nu at t_k."""

    t: FloatArray
    eta: FloatArray
    nu: FloatArray
    tau: FloatArray
    eta_true: FloatArray
    nu_true: FloatArray
    thrust: FloatArray | None = None  # (N, n) each thruster's command (N) over [t_k, t_k+1), with ``thrusters``
    thruster_names: tuple[str, ...] = ()


def run_manoeuvres(
    vessel: VesselParams,
    programme: Programme,
    *,
    sample_period: float = 0.05,
    plant_dt: float = 0.01,
    lag: float = 0.0,
    sensors: SensorModel | None = None,
    thrusters: bool = False,
    deadband: float = 0.0,
) -> SimulatedRun:
    """The plan on the plant (module doc); the true state starts at rest at the origin."""
    sensors = sensors or SensorModel()
    if thrusters and lag > 0.0:
        raise ValueError("lag: with thrusters each thruster's time_constant is the lag; expected 0")
    sub = max(1, int(round(sample_period / plant_dt)))
    h = sample_period / sub
    delay = int(round(sensors.latency / h))
    n = int(round(programme.duration / sample_period))
    plant = Plant(vessel)
    through = ThrusterPlant(plant, deadband=deadband) if thrusters else None
    rng = np.random.default_rng(sensors.seed)
    s = [0.0] * 6 + (through.initial_forces() if through is not None else [])
    f = [0.0, 0.0]  # delivered thrust (N, N m)
    decay = math.exp(-h / lag) if lag > 0.0 else 0.0
    mean = lag / h * (1.0 - decay) if lag > 0.0 else 0.0
    history: list[list[float]] = [s]  # the true state at every plant step (latency)
    t_out, meas, tau_out, truth, thrust = [], [], [], [], []
    for k in range(n + 1):
        t = k * sample_period
        seen = history[max(0, len(history) - 1 - delay)][:6]
        noisy = np.array(seen) + rng.standard_normal(6) * (
            sensors.position,
            sensors.position,
            sensors.heading,
            sensors.velocity,
            sensors.velocity,
            sensors.yaw_rate,
        )
        tau = programme.wrench(t, float(noisy[2]))
        forces: tuple[float, ...] = ()
        if through is not None:  # the allocator's forces and the wrench they give; the thrusters' (dead zone)
            alloc = through.allocator.allocate(tau[0], tau[1], 0.0)
            thrust.append(alloc.forces)
            forces, tau = through.command(*tau).forces, (alloc.achieved[0], alloc.achieved[2])
        t_out.append(t)
        meas.append(noisy)
        tau_out.append(tau)
        truth.append(list(s[:6]))
        if k == n:
            break
        if through is not None:
            for j in range(sub):
                s = through.step(t + j * h, s, forces, h, "rk3")
                history.append(s)
            del history[: max(0, len(history) - delay - 2)]
            continue
        for j in range(sub):
            # the lag's mean force over the substep drives the hull; then its exact end value
            acting = [c + (fi - c) * mean if lag > 0.0 else c for c, fi in zip(tau, f, strict=True)]
            s = plant.step(t + j * h, s, acting[0], acting[1], h, "rk3")
            f = [c + (fi - c) * decay for c, fi in zip(tau, f, strict=True)] if lag > 0.0 else list(tau)
            history.append(s)
        del history[: max(0, len(history) - delay - 2)]
    m, tr = np.array(meas), np.array(truth)
    names = through.names if through is not None else ()
    thrust_arr = np.array(thrust) if through is not None else None
    return SimulatedRun(np.array(t_out), m[:, :3], m[:, 3:], np.array(tau_out), tr[:, :3], tr[:, 3:], thrust_arr, names)


def _ns(msg_t: float) -> dict[str, int]:
    sec, nsec = divmod(int(round(msg_t * 1e9)), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec}


def _vec(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(x=float(x), y=float(y), z=float(z))


def odometry_message(t: float, convention: str, eta: Any, nu: Any) -> SimpleNamespace:
    """nav_msgs/Odometry as attributes (frame ids of ``convention``), from NED/FRD values."""
    wx, wy, yaw = frames.pose_ned_to(convention, float(eta[0]), float(eta[1]), float(eta[2]))
    q = frames.yaw_to_quaternion(yaw)
    bu, bv, br = frames.body_twist_frd_to(convention, float(nu[0]), float(nu[1]), float(nu[2]))
    header = SimpleNamespace(stamp=SimpleNamespace(**_ns(t)), frame_id=frames.DEFAULT_WORLD_FRAME[convention])
    pose = SimpleNamespace(position=_vec(wx, wy), orientation=SimpleNamespace(x=0.0, y=0.0, z=float(q.z), w=float(q.w)))
    twist = SimpleNamespace(linear=_vec(bu, bv), angular=_vec(0.0, 0.0, br))
    return SimpleNamespace(
        header=header,
        child_frame_id=frames.DEFAULT_BODY_FRAME[convention],
        pose=SimpleNamespace(pose=pose, covariance=[0.0] * 36),
        twist=SimpleNamespace(twist=twist, covariance=[0.0] * 36),
    )


def wrench_message(t: float, convention: str, tau_u: float, tau_r: float) -> SimpleNamespace:
    fx, tz = frames.body_wrench_frd_to(convention, float(tau_u), float(tau_r))
    header = SimpleNamespace(stamp=SimpleNamespace(**_ns(t)), frame_id=frames.DEFAULT_BODY_FRAME[convention])
    return SimpleNamespace(header=header, wrench=SimpleNamespace(force=_vec(fx), torque=_vec(0.0, 0.0, tz)))


def write_recording(
    path: str | Path,
    run: SimulatedRun,
    *,
    convention: str = frames.ENU,
    metadata: dict[str, str] | None = None,
    overwrite: bool = False,
    wrench: bool = True,
) -> Path:
    """The run as MCAP: ``/odom`` and (``wrench``) ``/wrench_applied`` at t_k (log time = stamp), and a run
    through the thrusters' commands on ``/thrusters/<name>/cmd`` (std_msgs/Float64, log time t_k + 2 us)."""
    from mcap_ros2._dynamic import serialize_dynamic

    types = {"/odom": "nav_msgs/msg/Odometry"}
    if wrench:
        types["/wrench_applied"] = "geometry_msgs/msg/WrenchStamped"
    thruster_topics = ["/" + thruster_topic(name) for name in run.thruster_names]
    types.update({topic: THRUSTER_TYPE for topic in thruster_topics})
    encoders = {}
    for topic, type_name in types.items():
        _, text = message_definition(type_name)
        short = type_name.replace("/msg/", "/")
        encoders[topic] = serialize_dynamic(short, text)[short]
    qos = [QosProfile(history="keep_last", depth=100, durability="volatile")]
    # log times: a wall clock, the stamps stay the run's; but a thruster command's only time is its log time,
    # which a recorder on the boat's clock shares with the odometry's stamps: then the stamps' clock
    base = 0 if thruster_topics else 1_700_000_000_000_000_000
    out = Path(path)
    with Rosbag2McapWriter(out, overwrite=overwrite) as w:
        if metadata:
            w.add_metadata("iqv_manoeuvres", metadata)
        ch = {topic: w.add_topic(topic, types[topic], offered_qos_profiles=qos) for topic in types}
        for k, t in enumerate(run.t):
            log = base + int(round(t * 1e9))
            odom = odometry_message(float(t), convention, run.eta[k], run.nu[k])
            w.write(ch["/odom"], encoders["/odom"](odom), log, log, k + 1)
            if wrench:
                msg = wrench_message(float(t), convention, run.tau[k, 0], run.tau[k, 1])
                w.write(ch["/wrench_applied"], encoders["/wrench_applied"](msg), log + 1000, log, k + 1)
            for i, topic in enumerate(thruster_topics):
                assert run.thrust is not None
                data = encoders[topic](SimpleNamespace(data=float(run.thrust[k, i])))
                w.write(ch[topic], data, log + 2000, log + 2000, k + 1)
    return out
