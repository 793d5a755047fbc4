"""A stand-in for a real vessel driver, on the wall clock (a test tool, not part of the node set).

The "vessel" is the project's plant model of a vessel file with its thruster
layout: it steps at ``--rate`` Hz of the steady clock; each thruster's force
command (``thrusters/<name>/cmd``, std_msgs/Float64, N) takes effect
``--latency`` s after it arrived, is clipped to the thruster's limits and goes
through the thruster's first-order lag; the delivered forces give the wrench
(thrusters.configuration_matrix) the plant integrates. It publishes ``odom``
(nav_msgs/Odometry, stamped with the wall-clock time of the measurement,
ENU/FLU) with Gaussian position noise of ``--noise`` m, and the true state on
``odom_truth``. Every true state is appended to ``--truth`` (JSON lines) at
shutdown, so a test scores the real tracking error, not the noisy one.

    python fake_driver.py --vessel catamaran_usv.yaml --start 9 -1 1.5708 --truth out.jsonl
"""

from __future__ import annotations

import argparse
import collections
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import VesselParams, load_vessel
from iqv_vessel_sim.sim.integrators import get_integrator
from iqv_vessel_sim.sim.plant import Plant
from iqv_vessel_sim.thrusters import ThrusterLag, configuration_matrix


class DriverPlant:
    """Plant + command latency + thruster limits and lag (pure; time in seconds)."""

    def __init__(self, vessel: VesselParams, start: Sequence[float], latency: float, seed: int = 1) -> None:
        if not vessel.thrusters:
            raise ValueError(f"{vessel.name}: the fake driver needs a thruster layout")
        self.vessel = vessel
        self.plant = Plant(vessel)
        self.step_fn = get_integrator("rk4")
        self.B = configuration_matrix(vessel.thrusters)
        self.lower = np.array([-t.max_reverse for t in vessel.thrusters])
        self.upper = np.array([t.max_forward for t in vessel.thrusters])
        self.lag = ThrusterLag(vessel.thrusters)
        self.latency = latency
        self.state = list(start) + [0.0, 0.0, 0.0]
        self.pending: collections.deque[tuple[float, int, float]] = collections.deque()
        self.active = np.zeros(len(vessel.thrusters))
        self.rng = np.random.default_rng(seed)

    def command(self, t_arrival: float, index: int, force: float) -> None:
        self.pending.append((t_arrival + self.latency, index, force))

    def advance(self, t: float, dt: float) -> list[float]:
        """Apply the commands due by t, then integrate [t, t + dt) with the lagged thrust held."""
        while self.pending and self.pending[0][0] <= t:
            _, i, f = self.pending.popleft()
            self.active[i] = f
        delivered = self.lag.step(np.clip(self.active, self.lower, self.upper).tolist(), dt)
        X, _, N = self.B @ delivered
        self.state = self.step_fn(self.plant.derivative, t, self.state, dt, float(X), float(N))
        return self.state

    def measured(self, noise: float) -> list[float]:
        s = list(self.state)
        if noise > 0.0:
            s[0] += float(self.rng.normal(0.0, noise))
            s[1] += float(self.rng.normal(0.0, noise))
        return s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vessel", default="catamaran_usv.yaml")
    ap.add_argument("--start", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "PSI"))
    ap.add_argument("--rate", type=float, default=20.0, help="Hz")
    ap.add_argument("--latency", type=float, default=0.1, help="s, command to thrust")
    ap.add_argument("--noise", type=float, default=0.05, help="m, position noise (1 sigma)")
    ap.add_argument("--truth", type=Path, required=True)
    args = ap.parse_args(argv)

    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from iqv_vessel_sim import frames
    from iqv_vessel_sim.ros import conversions as conv

    signal.signal(signal.SIGINT, signal.default_int_handler)
    vessel = load_vessel(resolve_config_file(args.vessel, "vessels"))
    driver = DriverPlant(vessel, args.start, args.latency)
    rclpy.init(args=[])
    node = rclpy.create_node("fake_driver")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for i, t in enumerate(vessel.thrusters):

        def on_command(msg: Float64, i: int = i) -> None:
            driver.command(time.monotonic(), i, msg.data)

        node.create_subscription(Float64, f"thrusters/{t.name}/cmd", on_command, qos)
    world, body = frames.resolve_frame_ids(frames.ENU)
    pub = node.create_publisher(Odometry, "odom", qos)
    pub_truth = node.create_publisher(Odometry, "odom_truth", qos)
    odom, truth = conv.new_odometry(world, body), conv.new_odometry(world, body)
    dt = 1.0 / args.rate
    log: list[dict[str, float | list[float]]] = []
    t_prev = [time.monotonic()]

    def tick() -> None:
        now = time.monotonic()
        driver.advance(now, now - t_prev[0])  # the real elapsed time: a late tick integrates longer
        t_prev[0] = now
        stamp = node.get_clock().now().nanoseconds
        s = driver.state
        m = driver.measured(args.noise)
        pub.publish(conv.fill_odometry(odom, stamp, frames.ENU, m[0], m[1], m[2], m[3], m[4], m[5]))
        pub_truth.publish(conv.fill_odometry(truth, stamp, frames.ENU, *s))
        log.append(
            {
                "ns": stamp,
                "t": stamp * 1e-9,
                "x": s[0],
                "y": s[1],
                "psi": s[2],
                "u": s[3],
                "v": s[4],
                "r": s[5],
                "f": [float(f) for f in driver.lag.forces],
            }
        )

    node.create_timer(dt, tick)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        args.truth.write_text("".join(json.dumps(row) + "\n" for row in log))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
