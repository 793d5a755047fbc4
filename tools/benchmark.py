#!/usr/bin/env python3
"""Benchmarks: prints figures, asserts nothing (run with `make bench`).

    python tools/benchmark.py [SECTION ...]     # sections: offline, nodes, recording, intruder, flood,
                                                # campaign, tuning, sensors, kernel-reference
                                                # (campaign-path: the last part of campaign alone)
    python tools/benchmark.py flood:odom,none   # the flood section for some inputs only
                                                # (none, odom, /clock, wrench_cmd)

Each section is one function below; it prints its own figures. Timings are
best-of-N wall-clock on this machine, so compare ratios rather than absolutes
when the machine is busy.
"""

from __future__ import annotations

import functools
import os
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics"):
    sys.path.insert(0, str(ROOT / "src" / _pkg))
sys.path.insert(0, str(ROOT / "tests"))


def best_of(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# ---------------------------------------------------------------------------
# Offline engine
# ---------------------------------------------------------------------------
def offline_figures() -> None:
    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario, load_scenario_dict

    from oracle import run_oracle

    print("== offline engine: Kambara cycloid, variable disturbances, T = 500 s, dt = 0.03 s ==")
    for coupling in ("sampled", "continuous"):
        scenario = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", [f"coupling={coupling}"])
        steps = scenario.steps
        seconds = best_of(functools.partial(run, scenario), 5)
        note = " (target < 0.3 s)" if coupling == "sampled" else ""
        print(
            f"  {coupling:<10} {steps} steps in {seconds:.3f} s  -> {steps / seconds:,.0f} steps/s, run + metrics{note}"
        )
    data, _ = load_scenario_dict(ROOT / "config/scenarios/kambara_cycloid_var.yaml", ["duration=50"])
    engine_s = best_of(
        lambda: run(load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", ["duration=50"])), 3
    )
    oracle_s = best_of(lambda: run_oracle(data), 1)
    print(
        f"  50 s sampled run: engine {engine_s:.3f} s, numpy matrix-form oracle (tests/oracle.py) {oracle_s:.3f} s, "
        f"ratio oracle/engine = {oracle_s / engine_s:.1f}x"
    )
    print("== offline engine: catamaran circle, T = 120 s, dt = 0.05 s, the box vs plant_thrusters ==")
    for label, sets in (
        ("box (plant_saturation)", []),
        ("plant_thrusters", ["plant_thrusters={yaw_weight: 2.0}", "plant_saturation=false"]),
    ):
        for coupling in ("sampled", "continuous"):
            scenario = load_scenario(ROOT / "config/scenarios/catamaran_circle.yaml", sets + [f"coupling={coupling}"])
            seconds = best_of(functools.partial(run, scenario), 3)
            print(
                f"  {label:<24} {coupling:<10} {scenario.steps} steps in {seconds:.3f} s  -> "
                f"{scenario.steps / seconds:,.0f} steps/s"
            )


# ---------------------------------------------------------------------------
# The node set through separate processes
# ---------------------------------------------------------------------------
def node_set_figures() -> None:
    """Lockstep steps/s and real-time factor of the 500 s Kambara cycloid through the node set's processes
    as iqv-experiment runs it (recorded by recorder_node; the series read from its file), the controller's
    latency (odometry callback entry -> wrench published, perf_counter, p50/p99), the CPU a step (getrusage:
    this process, which runs the experiment, and its children, the nodes; less load-bound than the rates),
    and beside it the floor: one rclpy round trip Odometry -> WrenchStamped between two bare processes."""
    import resource
    import tempfile

    def cpu_s(who: int) -> float:
        r = resource.getrusage(who)
        return r.ru_utime + r.ru_stime

    try:
        from iqv_metrics.nodeset import domains, experiment
    except ImportError as exc:  # pragma: no cover - outside tools/ros-env
        print(f"== node set: skipped ({exc}; run inside tools/ros-env) ==")
        return
    name = "kambara_cycloid_var"
    print(f"== load before: {_load()} ==")
    _floor_figures(domains.free_domain(os.getpid()))
    for clock_every in (1, 10):
        print(
            f"== node set, lockstep through separate processes: {name}, T = 500 s, dt = 0.03 s, "
            f"/clock every {clock_every} step(s), recorded (recorder_node) =="
        )
        with tempfile.TemporaryDirectory(prefix="iqv-bench-") as tmp:
            own0, nodes0 = cpu_s(resource.RUSAGE_SELF), cpu_s(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            res = experiment.run_experiment(
                ROOT / "config" / "scenarios" / f"{name}.yaml",
                None,
                Path(tmp),
                domain_id=domains.free_domain(os.getpid()),
                param_overrides={"sim": {"clock_every": clock_every}},
            )
            wall = time.perf_counter() - t0
            own, nodes = cpu_s(resource.RUSAGE_SELF) - own0, cpu_s(resource.RUSAGE_CHILDREN) - nodes0
        s, c = res.sim_stats, res.controller_stats
        if not res.ok:
            print(f"  run failed: error={res.error} problems={res.problems} missing={len(res.missing_samples)}")
            continue
        print(
            f"  {s['steps']} steps in {float(s['wall_s']):.2f} s (simulator clock, handshake to t_n) -> "
            f"{float(s['steps_per_s']):,.0f} steps/s (target >= 1,000), real-time factor "
            f"{float(s['real_time_factor']):.1f} (target >= 30); timeouts {s['timeouts']}"
        )
        print(f"  whole experiment (start-up, recording, stop, series, metrics, the MCAP's evaluation): {wall:.1f} s")
        steps = max(int(s["steps"]), 1)
        print(
            f"  CPU a step, start-up to result: {(own + nodes) / steps * 1e3:.2f} ms (the experiment's process "
            f"{own / steps * 1e3:.2f} ms, the nodes {nodes / steps * 1e3:.2f} ms)"
        )
        print(
            f"  controller latency, odometry receipt -> wrench publish: p50 {c['latency_p50_us']} us, "
            f"p99 {c['latency_p99_us']} us (target p99 < 1,000 us), max {c['latency_max_us']} us "
            f"over {c['latency_count']} samples"
        )
    _floor_figures(domains.free_domain(os.getpid()))
    print(f"== load after: {_load()} ==")
    print(
        "  (figures depend on the machine's load: a step wakes the simulator and the controller (the odometry;"
        " /clock is taken at it), the trajectory and recorder_node take theirs every 10 ms; 2 cores)"
    )


def _load() -> str:
    try:
        return "load average " + " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "load average unknown"


FLOOR_ROUND_TRIPS = 3000


def _floor_echo() -> None:
    """Child of _floor_figures: answer every odometry message with a WrenchStamped of its stamp (raw bytes in
    and out, the SingleThreadedExecutor), until SIGINT."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException

    from iqv_vessel_sim.ros.cdr import wrench_to_cdr
    from iqv_vessel_sim.ros.node_support import data_qos

    rclpy.init()
    node = rclpy.create_node("iqv_bench_echo")
    pub = node.create_publisher(WrenchStamped, "bench_wrench", data_qos(10))
    msg = WrenchStamped()

    def on_odom(data: bytes) -> None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = struct.unpack_from("<iI", data, 4)
        pub.publish(wrench_to_cdr(msg))

    node.create_subscription(Odometry, "bench_odom", on_odom, data_qos(10), raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _floor_ping(count: int) -> None:
    """Child of _floor_figures: publish odometry, wait for its answer, ``count`` times; print the rate."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from iqv_vessel_sim.ros.cdr import odometry_to_cdr
    from iqv_vessel_sim.ros.node_support import data_qos

    rclpy.init()
    node = rclpy.create_node("iqv_bench_ping")
    pub = node.create_publisher(Odometry, "bench_odom", data_qos(10))
    answered = [-1]

    def on_wrench(data: bytes) -> None:
        answered[0] = struct.unpack_from("<i", data, 4)[0]

    node.create_subscription(WrenchStamped, "bench_wrench", on_wrench, data_qos(10), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    end = time.monotonic() + 30.0
    while answered[0] < 0 and time.monotonic() < end:  # until the echo answers (both sides matched)
        pub.publish(odometry_to_cdr(msg))
        executor.spin_once(timeout_sec=0.05)
    t0 = time.perf_counter()
    for k in range(1, count + 1):
        msg.header.stamp.sec = k
        pub.publish(odometry_to_cdr(msg))
        while answered[0] != k:
            executor.spin_once(timeout_sec=1.0)
    print(f"round_trips {count} {time.perf_counter() - t0:.6f}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def _floor_figures(domain: int) -> None:
    """The floor of a lockstep step: one Odometry -> WrenchStamped round trip between two bare processes."""

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    echo = subprocess.Popen(_child("_floor_echo()"), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        ping = subprocess.run(
            _child("_floor_ping(int(sys.argv[2]))", FLOOR_ROUND_TRIPS),
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        _stop_child(echo)
    line = next((ln for ln in ping.stdout.splitlines() if ln.startswith("round_trips")), None)
    if line is None:
        print(f"  floor: failed\n{ping.stdout}{ping.stderr}")
        return
    n, seconds = int(line.split()[1]), float(line.split()[2])
    print(
        f"  floor, bare rclpy round trip Odometry -> WrenchStamped between two processes (SingleThreadedExecutor): "
        f"{n / seconds:,.0f} round trips/s, {seconds / n * 1e6:.0f} us each (the node set's ceiling)"
    )


# ---------------------------------------------------------------------------
# Recording and evaluation
# ---------------------------------------------------------------------------
def _child(call: str, *args: object) -> list[str]:
    """The argv of a fresh interpreter that runs ``benchmark.<call>`` (a DDS participant of its own);
    ``call`` reads ``args`` as sys.argv[2:], as text."""
    setup = "import sys; sys.path.insert(0, sys.argv[1]); import benchmark; "
    return [sys.executable, "-c", setup + "benchmark." + call, str(Path(__file__).resolve().parent), *map(str, args)]


def _stop_child(child: subprocess.Popen[str] | subprocess.Popen[bytes], timeout: float = 10.0) -> str:
    """SIGINT ``child`` (a _child participant) and wait ``timeout`` s for it to stop, else kill it; its
    stdout ("" when not piped)."""
    import signal

    child.send_signal(signal.SIGINT)
    try:
        out, _ = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
    return out.decode() if isinstance(out, bytes) else out or ""


def _bench_publisher(topic: str, count: int, rate: float, depth: int) -> None:
    """Child process of recording_figures: publish ``count`` std_msgs/Header at ``rate`` msgs/s
    (0 = as fast as possible), reliable keep-last ``depth``, once the recorder has matched."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header

    rclpy.init()
    node = rclpy.create_node("iqv_bench_publisher")
    pub = node.create_publisher(
        Header, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    )
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.02)
    time.sleep(0.5)
    msg = Header()
    msg.frame_id = "bench"
    batch = max(1, int(rate / 500)) if rate > 0 else count
    t0 = time.perf_counter()
    k = 0
    while k < count:
        for _ in range(min(batch, count - k)):
            msg.stamp.sec = k
            pub.publish(msg)
            k += 1
        if rate > 0:
            ahead = t0 + k / rate - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
    elapsed = time.perf_counter() - t0
    print(f"published {count} {elapsed:.6f}", flush=True)
    time.sleep(1.0)  # let the reliable reader fetch the tail
    node.destroy_node()
    rclpy.try_shutdown()


def _recorder_run(tmp: Path, rate: float, count: int, depth: int, env: dict[str, str]) -> dict[str, float]:
    import signal
    import subprocess

    from iqv_metrics.bag.reader import read_recording

    out = tmp / f"bench-{int(rate)}.mcap"
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "iqv_metrics.bag.recorder_node",
            "--ros-args",
            "-p",
            f"output:={out}",
            "-p",
            "topics:=['/iqv_bench']",
            "-p",
            f"qos_depth:={depth}",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        pub = subprocess.run(
            _child(
                "_bench_publisher('/iqv_bench', int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]))",
                count,
                rate,
                depth,
            ),
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        rec.send_signal(signal.SIGINT)
        log, _ = rec.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
    line = next((ln for ln in pub.stdout.splitlines() if ln.startswith("published")), None)
    if line is None or rec.returncode != 0:
        raise RuntimeError(f"benchmark run failed:\n{pub.stdout}{pub.stderr}\n{log}")
    published_s = float(line.split()[2])
    r = read_recording(out)
    seqs = sorted({m.sequence for m in r.messages})
    times = [m.log_time for m in r.messages]
    span = (max(times) - min(times)) * 1e-9 if len(times) > 1 else float("nan")
    return {
        "published": count,
        "publish_rate": count / published_s,
        "recorded": len(r.messages),
        "dropped": count - len(set(seqs) & set(range(1, count + 1))),
        "recorded_rate": len(r.messages) / span if span > 0 else float("nan"),
        "mb": out.stat().st_size / 1e6,
    }


def recording_figures() -> None:
    """Recorder throughput (small messages, drops counted by publication sequence numbers) and the
    evaluator's MB/s on a large recording."""
    import os
    import random
    import tempfile

    try:
        import rclpy  # noqa: F401
    except ImportError as exc:  # pragma: no cover - outside tools/ros-env
        print(f"== recording: skipped ({exc}; run inside tools/ros-env) ==")
        return
    sys.path.insert(0, str(ROOT / "tests" / "recording"))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT / "src" / p) for p in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")]
        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
    )
    env.setdefault("ROS_DOMAIN_ID", str(random.Random().randint(150, 230)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    depth = 10000
    print(
        "== recorder_node throughput: std_msgs/Header (~20 B) on one topic, reliable, keep-last "
        f"{depth} on both sides; drops = sequence numbers 1..N missing from the file =="
    )
    with tempfile.TemporaryDirectory(prefix="iqv-bench-rec-") as tmp:
        for rate, count in ((20000.0, 200_000), (40000.0, 200_000), (0.0, 200_000)):
            try:
                f = _recorder_run(Path(tmp), rate, count, depth, env)
            except (RuntimeError, OSError) as exc:
                print(f"  rate {rate:g}: failed: {exc}")
                continue
            target = f"{rate:,.0f} msgs/s paced" if rate > 0 else "as fast as the publisher can"
            print(
                f"  {target:<24} published {f['published']:,} at {f['publish_rate']:,.0f} msgs/s; recorded "
                f"{f['recorded']:,} ({f['recorded_rate']:,.0f} msgs/s by receive time), dropped {f['dropped']:,}"
                + ("  (target: 20,000 msgs/s, no drops)" if rate == 20000.0 else "")
            )

    from iqv_metrics.bag.reader import read_recording
    from iqv_metrics.evaluation.evaluate_cli import evaluate_recording

    from synth import short_scenario, write_run

    duration = 2000.0
    print(
        f"== iqv-metrics on a large recording: Kambara cycloid, T = {duration:g} s, dt = 0.03 s "
        "(odom, controller/internals, wrench_applied, /clock) =="
    )
    with tempfile.TemporaryDirectory(prefix="iqv-bench-eval-") as tmp:
        path = Path(tmp) / "large.mcap"
        write_run(path, short_scenario("kambara_cycloid_var", duration=duration), chunk_size=768 * 1024)
        mb = path.stat().st_size / 1e6
        n_msgs = len(read_recording(path).messages)
        read_s = best_of(lambda: read_recording(path), 3)
        eval_s = best_of(lambda: evaluate_recording(path), 3)
        samples = int(round(duration / 0.03)) + 1
        print(
            f"  {mb:.1f} MB, {n_msgs:,} messages: read {read_s:.2f} s ({mb / read_s:.0f} MB/s); "
            f"read + decode + series + metrics {eval_s:.2f} s -> {mb / eval_s:.1f} MB/s, "
            f"{samples / eval_s:,.0f} samples/s"
        )


# ---------------------------------------------------------------------------
# Who commands the vessel: a second process competing on wrench_cmd
# ---------------------------------------------------------------------------
INTRUDER_WRENCH = (77.0, -7.0)  # (tau_u N, tau_r N m) FRD: a value the controller never sends exactly
#: (label, first step the intruder answers; -1: a silent publisher that never publishes)
INTRUDER_CASES = (("silent publisher", -1), ("intruder from the start", 0), ("intruder from step 100", 100))


def _intruder(start_step: int, dt: float) -> None:
    """Child process of intruder_figures: a second publisher on wrench_cmd, there before the run starts.

    ``start_step`` < 0: it never publishes. Else, once the controller's publisher is on the topic too,
    it answers every odometry sample from t = start_step dt on with INTRUDER_WRENCH at the sample's
    stamp, as the controller does (so in lockstep the two race for each step)."""
    import rclpy
    import rclpy.executors
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from iqv_vessel_sim.ros import conversions as conv

    rclpy.init()
    node = rclpy.create_node("intruder")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(WrenchStamped, "wrench_cmd", qos)
    msg = conv.new_wrench("base_link")
    first_ns = start_step * conv.seconds_to_ns(dt)

    def on_odom(odom: Odometry) -> None:
        ns = conv.stamp_ns(odom.header.stamp)
        if start_step < 0 or ns < first_ns or node.count_publishers("wrench_cmd") < 2:
            return
        pub.publish(conv.fill_wrench(msg, ns, "enu", *INTRUDER_WRENCH))

    node.create_subscription(Odometry, "odom", on_odom, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _offline_metrics(path: Path, sets: list[str]) -> dict[str, float]:
    from dataclasses import replace

    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario

    sc = load_scenario(path, sets)
    return run(sc if sc.coupling == "sampled" else replace(sc, coupling="sampled")).metrics


def intruder_figures() -> None:
    """A second publisher on wrench_cmd, there before the run starts (INTRUDER_CASES), in lockstep and in
    real time (x1, waiting for late commands), Kambara cycloid, 9 s: the steps run, the steps whose
    applied wrench was the intruder's, the steps at the fail-safe (zero thrust), and for the silent
    publisher the largest relative difference of the run's metrics from the offline sampled run."""
    import tempfile

    import numpy as np

    try:
        from iqv_metrics.nodeset import domains, experiment, processes
    except ImportError as exc:  # pragma: no cover - outside tools/ros-env
        print(f"== intruder: skipped ({exc}; run inside tools/ros-env) ==")
        return
    name, duration, dt = "kambara_cycloid_var", 9.0, 0.03
    path, sets = ROOT / "config" / "scenarios" / f"{name}.yaml", [f"duration={duration:g}", "plant_saturation=true"]
    offline = _offline_metrics(path, sets)
    for pacing in ("lockstep", "realtime"):
        print(f"== who commands wrench_cmd, {pacing}: {name}, {duration:g} s, {round(duration / dt) + 1} samples ==")
        for label, start_step in INTRUDER_CASES:
            domain = domains.free_domain(os.getpid())
            child = subprocess.Popen(
                _child("_intruder(int(sys.argv[2]), float(sys.argv[3]))", start_step, dt),
                env=processes.node_environment(domain),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            t0 = time.monotonic()
            try:
                with tempfile.TemporaryDirectory(prefix="iqv-bench-intruder-") as tmp:
                    res = experiment.run_experiment(
                        path,
                        sets,
                        Path(tmp),
                        domain_id=domain,
                        pacing=pacing,
                        record=False,
                        # the silent case must equal offline: no step may time out on a loaded machine
                        command_timeout=10.0 if start_step < 0 else 0.1,
                        stall_timeout=20.0,
                    )
            finally:
                _stop_child(child)
            wall = time.monotonic() - t0
            s = res.sim_stats
            keys = ("steps", "failsafe_steps", "refused_commands", "contests", "publishers", "commander")
            sim = ", ".join(f"{k} {s[k]}" for k in keys if k in s)
            if res.series is None:
                print(f"  {label}: run not completed in {wall:.0f} s ({res.error}); simulator: {sim}")
                continue
            ser = res.series.series
            tu, tr = np.asarray(ser["tau_u_applied"]), np.asarray(ser["tau_r_applied"])
            won = int(np.sum((tu == INTRUDER_WRENCH[0]) & (tr == INTRUDER_WRENCH[1])))
            line = f"  {label}: intruder won {won} of {len(tu)} steps; simulator: {sim}; wall {wall:.1f} s"
            if res.metrics:
                common = sorted(set(offline) & set(res.metrics))
                diff = max(abs(res.metrics[k] - offline[k]) / max(abs(offline[k]), 1e-300) for k in common)
                line += f"; metrics vs offline: max rel diff {diff:.1e}"
            print(line)


# ---------------------------------------------------------------------------
# Flood: bad messages at ~20 k msg/s on the node set's inputs
# ---------------------------------------------------------------------------
def _flooder(topic: str, rate: float, seconds: float) -> None:
    """Child process of flood_figures: publish bad messages on ``topic`` at ``rate`` msg/s for ``seconds``
    (odom: NaN, stale and far-future stamps in turn; wrench_cmd: stale and future stamps, NaN; /clock:
    negative stamps), reliable keep-last 10 (a reliable reader only matches a reliable writer)."""
    import math

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from iqv_vessel_sim.ros import conversions as conv

    rclpy.init()
    node = rclpy.create_node("flooder")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    if topic == "odom":
        msgs = []
        for x, ns in ((math.nan, 10**9), (0.0, 0), (0.0, 10**18)):
            m = conv.new_odometry("odom", "base_link")
            conv.fill_odometry(m, ns, "enu", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            m.pose.pose.position.x = x
            msgs.append(m)
        pub = node.create_publisher(Odometry, topic, qos)
    elif topic == "wrench_cmd":
        msgs = [
            conv.fill_wrench(conv.new_wrench("base_link"), ns, "enu", tu, 0.0)
            for ns, tu in ((0, 1.0), (10**18, 1.0), (30_000_000, math.nan))
        ]
        pub = node.create_publisher(WrenchStamped, topic, qos)
    else:
        m = Clock()
        m.clock.sec = -1
        msgs = [m]
        pub = node.create_publisher(Clock, topic, qos)
    batch = max(1, int(rate / 500))
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < seconds:
        for _ in range(batch):
            pub.publish(msgs[k % len(msgs)])
            k += 1
        ahead = t0 + k / rate - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
    print(f"flooded {k} {time.perf_counter() - t0:.3f}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


FLOOD_INPUTS = ("none", "odom", "/clock", "wrench_cmd")


def flood_figures(inputs: tuple[str, ...] = FLOOD_INPUTS) -> None:
    """Lockstep steps/s of the node set (Kambara cycloid, 30 s = 1,000 steps) with no flood, then with a
    second process flooding one input at ~20 k msg/s with bad messages; printed, not asserted.
    The domain is ROS_DOMAIN_ID when set (isolation from other runs on the host), else a picked one."""
    import os
    import subprocess
    import tempfile

    try:
        from iqv_metrics.nodeset import domains, experiment, processes
    except ImportError as exc:  # pragma: no cover - outside tools/ros-env
        print(f"== flood: skipped ({exc}; run inside tools/ros-env) ==")
        return
    name, rate = "kambara_cycloid_var", 20000.0
    print(
        f"== flood: lockstep through separate processes, {name}, 30 s (1,000 steps), a flooder at {rate:,.0f} msg/s =="
    )
    for which in inputs:
        topic = None if which == "none" else which
        domain = (
            int(os.environ["ROS_DOMAIN_ID"]) if os.environ.get("ROS_DOMAIN_ID") else domains.free_domain(os.getpid())
        )
        env = processes.node_environment(domain)
        child = None
        if topic is not None:
            child = subprocess.Popen(
                _child("_flooder(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))", topic, rate, 120),
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            time.sleep(1.0)
        try:
            with tempfile.TemporaryDirectory(prefix="iqv-bench-flood-") as tmp:
                res = experiment.run_experiment(
                    ROOT / "config" / "scenarios" / f"{name}.yaml",
                    ["duration=30"],
                    Path(tmp),
                    domain_id=domain,
                    record=False,
                    command_timeout=0.1,
                )
        finally:
            sent = ""
            if child is not None:
                sent = _stop_child(child).strip()
        s, c = res.sim_stats, res.controller_stats
        label = "no flood" if topic is None else f"flood on {topic}"
        print(
            f"  {label:<20} ok={res.ok}: {s.get('steps_per_s', '?')} steps/s, steps {s.get('steps')}, "
            f"sim timeouts {s.get('timeouts')}, refused {s.get('refused_commands')}, rejected "
            f"{s.get('rejected_commands')}; controller "
            + ", ".join(
                f"{k} {c[k]}"
                for k in (
                    "rejected_inputs",
                    "late_odometry",
                    "future_odometry",
                    "no_clock_odometry",
                    "stale_odometry",
                    "outlier_odometry",
                    "resets",
                    "zero_wrenches",
                )
                if k in c
            )
            + f", p99 {c.get('latency_p99_us')} us"
            + (f" (flooder: sent, seconds: {sent})" if sent else "")
        )
    print(
        "  (a flood on wrench_cmd is a second publisher there: the simulator refuses every command and "
        "steps on its failsafe, one step per command_timeout = 0.1 s)"
    )


# ---------------------------------------------------------------------------
# Campaigns: the engine's rate per run, and how much of it the campaign path keeps
# ---------------------------------------------------------------------------
def _src_env() -> dict[str, str]:
    """The environment of a child process that imports this checkout's src/, as this script does (not the
    install space, which lags the sources until the next build): the campaign path's processes, its Dask
    workers included, then run the same code as the bare kernel timed in this process."""
    paths = [str(ROOT / "src" / pkg) for pkg in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")]
    inherited = os.environ.get("PYTHONPATH")
    return dict(os.environ, PYTHONPATH=os.pathsep.join(paths + ([inherited] if inherited else [])))


def _kernel_compile_seconds(cache: str | None) -> float:
    """warm_up() in a fresh process with the kernel cache in ``cache`` (the first call compiles, later ones load).

    The process imports src/ (``_src_env``), as the campaign path's Dask workers do: numba's cache is
    keyed by the source path, so ``cache=None`` (the default directory) fills the workers' cache."""
    code = "from iqv_metrics.offline import batch; print(batch.warm_up())"
    env = _src_env() if cache is None else dict(_src_env(), NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


KERNEL_SHARED_TARGET = 11.0  # M vessel-steps/s, 1,000 runs sharing their time-only signals, 2 threads (quiet machine)


def kernel_figures() -> None:
    import tempfile

    import numpy as np

    from iqv_metrics.campaigns.spec import load_campaign
    from iqv_metrics.offline import batch
    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario

    print("== campaign: the batch kernel (numba), 500 s Kambara cycloid, variable disturbances, dt = 0.03 s ==")
    reason = batch.disabled_reason()
    if reason:
        print(f"  batch kernel unavailable here: {reason}")
        return
    with tempfile.TemporaryDirectory() as cache:
        cold = _kernel_compile_seconds(cache)
        cached = _kernel_compile_seconds(cache)
    print(f"  compile time in a fresh process: cold (empty cache) {cold:.1f} s, from the cache {cached:.2f} s")
    _kernel_compile_seconds(None)  # src/'s kernel in the default cache, for the Dask workers below
    batch.warm_up()
    scenario = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml")
    steps = scenario.steps
    single = batch.pack([scenario])
    one = best_of(lambda: batch.run_packed(single, threads=1), 5)
    plain = best_of(lambda: run(scenario), 2)
    print(
        f"  one run after compilation: {one * 1e3:.1f} ms = {steps / one:,.0f} vessel-steps/s "
        f"(single-run engine, plain Python: {plain * 1e3:.0f} ms = {steps / plain:,.0f}; {plain / one:.0f}x)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "kernel.yaml"
        path.write_text(
            "name: kernel\nbase: kambara_cycloid_var.yaml\nseed: 3\nruns: 1000\n"
            "random:\n  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}\n"
            "  disturbance: {scale: {dist: uniform, low: 0.5, high: 1.5}, random_phases: true}\n"
        )
        c = load_campaign(path)
        t0 = time.perf_counter()
        scenarios = [c.scenario(i)[0] for i in range(1000)]
        expand = (time.perf_counter() - t0) / 1000
        t0 = time.perf_counter()
        packed = batch.pack(scenarios)
        pack_s = (time.perf_counter() - t0) / 1000
    print(f"  per run outside the kernel: campaign expansion {expand * 1e3:.1f} ms, packing {pack_s * 1e3:.2f} ms")
    for n in (1, 10, 100, 1000, 10000):
        reps = -(-n // 1000)
        sub = batch.PackedBatch(
            np.tile(packed.floats, (reps, 1))[:n],
            np.tile(packed.ints, (reps, 1))[:n],
            np.tile(packed.terms, (reps, 1, 1, 1))[:n],
        )
        cells = []
        done = n * steps
        for threads in (1, 2):
            if n == 10000 and threads == 1:
                continue
            t0 = time.perf_counter()
            out = batch.run_packed(sub, threads=threads)
            seconds = time.perf_counter() - t0
            # a diverged run stops at diverged_at: count the steps actually taken
            div = out[:, -1]
            done = int(np.sum(np.where(np.isnan(div), steps, np.round(np.nan_to_num(div) / scenario.dt))))
            cells.append(f"{threads} thread(s) {seconds:.3f} s = {done / seconds / 1e6:.2f} M vessel-steps/s")
        print(f"  batch of {n:>5} runs ({done:,} vessel-steps): " + "; ".join(cells))
    print(
        "  (these batches draw each run's disturbance phases and scale: no two runs share a disturbance, so "
        "each evaluates its own)"
    )
    # runs that share the disturbance (the paper's (65)-(67)) share one table of it (batch.force_groups)
    with tempfile.TemporaryDirectory() as tmp:
        c = load_campaign(_campaign_file(Path(tmp) / "shared.yaml", "shared", 1000, 3))
        shared = batch.pack([c.scenario(i)[0] for i in range(1000)])
    same = batch.pack([scenario] * 1000)
    for what, p in (("the plant perturbed by +-10 %", shared), ("1,000 copies of the scenario", same)):
        seconds = best_of(functools.partial(batch.run_packed, p, threads=2), 3)
        out = batch.run_packed(p, threads=2)
        div = out[:, -1]
        done = int(np.sum(np.where(np.isnan(div), steps, np.round(np.nan_to_num(div) / scenario.dt))))
        rate = done / seconds / 1e6
        verdict = "met" if rate >= KERNEL_SHARED_TARGET else "not met"
        print(
            f"  1,000 runs sharing the paper's disturbance, {what} ({done:,} vessel-steps), 2 threads: "
            f"{seconds:.2f} s = {rate:.2f} M vessel-steps/s (target >= {KERNEL_SHARED_TARGET:.0f} M: {verdict})"
        )
    # the continuous coupling: the controller evaluated at every rk3 stage (three outputs per step)
    cont = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", ["coupling=continuous"])
    single_c = batch.pack([cont])
    one_c = best_of(lambda: batch.run_packed(single_c, threads=1), 5)
    many_c = batch.pack([cont] * 1000)
    two_c = best_of(lambda: batch.run_packed(many_c, threads=2), 3)
    print(
        f"  continuous coupling: one run {one_c * 1e3:.1f} ms = {steps / one_c / 1e6:.2f} M vessel-steps/s; "
        f"1,000 identical runs (one disturbance table) on 2 threads {two_c:.2f} s = "
        f"{1000 * steps / two_c / 1e6:.2f} M vessel-steps/s"
    )


def _campaign_file(path: Path, name: str, runs: int, seed: int, duration: float | None = None) -> Path:
    """A campaign of ``runs`` Kambara cycloid runs with the plant perturbed by +-10 % (the kernel covers it)."""
    sets = f"set: {{duration: {duration}}}\n" if duration is not None else ""
    path.write_text(
        f"name: {name}\nbase: kambara_cycloid_var.yaml\n{sets}seed: {seed}\nruns: {runs}\n"
        "random:\n  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}\n"
    )
    return path


def campaign_figures() -> None:
    kernel_figures()
    import tempfile
    import warnings

    from iqv_metrics.campaigns.run import connect, disconnect, run_campaign
    from iqv_metrics.campaigns.spec import load_campaign
    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario

    print("== campaign: Kambara cycloid, variable disturbances, dt = 0.03 s (the campaign path) ==")
    scenario = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml")
    one = best_of(lambda: run(scenario), 3)
    print(
        f"  one 500 s run, single-run engine: {one * 1e3:.0f} ms ({scenario.steps / one:,.0f} vessel-steps/s); "
        "the runs below go through the batch kernel"
    )
    warnings.filterwarnings("ignore", message="Port 8787 is already in use", category=UserWarning)

    # the clusters below are the campaign's own (run.connect) and close as a campaign's does (run.disconnect:
    # the client, then the worker processes killed, then the cluster): closed gracefully, a worker still
    # exiting (numba and LLVM) after the scheduler had gone logged a heartbeat's CommClosedError traceback
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        # Dask's own cost per task on a 2-process LocalCluster (no-op tasks)
        t0 = time.perf_counter()
        connection = connect(2, None)
        try:
            client = connection[0]
            start_up = time.perf_counter() - t0
            client.gather(client.map(abs, range(-20, 0), pure=False))
            t0 = time.perf_counter()
            client.gather(client.map(abs, range(-400, 0), pure=False))
            per_task = (time.perf_counter() - t0) / 400
        finally:
            disconnect(connection)
        print(
            f"  Dask LocalCluster (2 processes): start-up {start_up:.1f} s, {per_task * 1e3:.2f} ms per no-op task "
            f"= {100 * per_task / one:.2f} % of one 500 s engine run"
        )

        # 1 -> 2 workers: the same 1,000 runs of 500 s on clusters already up and warm
        # (each worker has loaded the kernel), so the figure is the work's, not the start-up's
        c1000 = load_campaign(_campaign_file(tmp / "speedup.yaml", "speedup", 1000, 4))
        warm = load_campaign(_campaign_file(tmp / "warm.yaml", "warm", 8, 5, duration=1.0))
        seconds: dict[int, float] = {}
        for workers in (1, 2):
            connection = connect(workers, None)
            try:
                address = connection[1].scheduler_address
                run_campaign(warm, tmp / f"warm{workers}", scheduler=address)
                t0 = time.perf_counter()
                summary = run_campaign(c1000, tmp / f"speedup{workers}", scheduler=address)
                seconds[workers] = time.perf_counter() - t0
            finally:
                disconnect(connection)
            print(
                f"  1,000 runs of 500 s, a warm LocalCluster of {workers} worker(s): {seconds[workers]:.1f} s = "
                f"{1000 / seconds[workers]:.0f} runs/s ({summary.diverged} diverged early, "
                f"{summary.chunk_size} runs per task)"
            )
        print(f"  speed-up from 1 to 2 Dask workers: {seconds[1] / seconds[2]:.2f}x")

    campaign_path_figures()


#: pairs of (campaign through the CLI, bare kernel) measured, alternating: this VM's timings vary by
#: 10-30 % from one minute to the next, so one pair can say 74 % or 94 % for the same code (three pairs
#: gave medians of 77-90 % for one code; five take the median past two such pairs)
CAMPAIGN_PATH_PAIRS = 5
#: the share of the bare kernel's rate the campaign path is to keep (the median of the pairs, as a process)
CAMPAIGN_PATH_TARGET = 0.85


def campaign_path_figures() -> None:
    """The campaign path against the bare kernel on a 10,000-run campaign of 500 s runs.

    The campaign runs through the CLI in its own process (so that its start-up is counted and its
    peak RSS is its own); the bare kernel is the same 10,000 runs, expanded and packed beforehand,
    on 2 numba threads in this process; the pairs alternate which goes first."""
    import math
    import re
    import statistics
    import tempfile

    import numpy as np

    from iqv_metrics.campaigns.spec import load_campaign
    from iqv_metrics.offline import batch

    def load_average() -> str:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())

    print(f"== campaign path: 10,000 runs of the 500 s Kambara cycloid, plant +-10 % ({load_average()}) ==")
    # the kernel in the default cache, which the CLI's workers load: after an edit of the kernel's sources
    # the first pair would otherwise time a compilation
    _kernel_compile_seconds(None)
    cli = [
        sys.executable,
        "-c",
        "import sys; from iqv_metrics.campaigns.cli import command; sys.exit(command())",
    ]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        big_file = _campaign_file(tmp / "big.yaml", "big", 10000, 2)
        big = load_campaign(big_file)
        t0 = time.perf_counter()
        scenarios = [big.scenario(i)[0] for i in range(big.total)]
        expand = time.perf_counter() - t0
        steps = scenarios[0].steps
        dt = scenarios[0].dt
        packed = batch.pack(scenarios)
        del scenarios
        print(f"  expansion alone (Campaign.scenario): {expand / big.total * 1e3:.2f} ms per run")
        ratios: list[float] = []
        own_ratios: list[float] = []
        cli_summary = ""

        def campaign(pair: int) -> tuple[float, subprocess.CompletedProcess[str]]:
            t0 = time.perf_counter()
            proc = subprocess.run(
                [*cli, "run", str(big_file), "--out", str(tmp / f"big{pair}"), "--workers", "2"],
                capture_output=True,
                text=True,
                check=True,
                env=_src_env(),  # the sources this process times the bare kernel of
            )
            return time.perf_counter() - t0, proc

        def bare() -> tuple[float, np.ndarray]:
            t0 = time.perf_counter()
            out = batch.run_packed(packed, threads=2)
            return time.perf_counter() - t0, out

        for pair in range(CAMPAIGN_PATH_PAIRS):
            load = load_average()
            # the order swapped every pair: the machine's speed drifts within a minute, and the side timed
            # second is not to be the one the drift always favours or slows
            if pair % 2 == 0:
                whole, proc = campaign(pair)
                kernel_s, out = bare()
            else:
                kernel_s, out = bare()
                whole, proc = campaign(pair)
            cli_summary = "; ".join(line.strip() for line in proc.stdout.splitlines()[-3:])
            div = out[:, -1]
            done = int(np.sum(np.where(np.isnan(div), steps, np.round(np.nan_to_num(div) / dt))))
            ratios.append(kernel_s / whole)
            # the campaign's own time (its summary line): from reading the output directory to the last
            # part written and the cluster closed, without the interpreter's start and imports
            own = re.search(r"this invocation: \d+ runs in ([0-9.]+) s", proc.stdout)
            own_s = float(own.group(1)) if own else math.nan
            own_ratios.append(kernel_s / own_s)
            print(
                f"  pair {pair + 1}: iqv-campaign run --workers 2 {whole:.1f} s as a process, {own_s:.1f} s by its "
                f"own clock = {done / whole / 1e6:.2f} / {done / own_s / 1e6:.2f} M vessel-steps/s; the bare kernel "
                f"on 2 threads {kernel_s:.1f} s = {done / kernel_s / 1e6:.2f} M vessel-steps/s; campaign path = "
                f"{100 * kernel_s / whole:.0f} % / {100 * kernel_s / own_s:.0f} % of the kernel's rate ({load})"
            )
        median = statistics.median(ratios)
        verdict = "met" if median >= CAMPAIGN_PATH_TARGET else "not met"
        print(
            f"  campaign path / bare kernel, median of {CAMPAIGN_PATH_PAIRS} pairs: {100 * median:.0f} % "
            f"(target >= {100 * CAMPAIGN_PATH_TARGET:.0f} %: {verdict}) as a process (interpreter, imports, "
            f"kernel load, expansion, the workers, Parquet), {100 * statistics.median(own_ratios):.0f} % by the "
            f"campaign's own clock (kernel load, expansion, the workers, Parquet)\n"
            f"  the last campaign's summary: {cli_summary}"
        )


# ---------------------------------------------------------------------------
# Gain tuning (iqv-tune)
# ---------------------------------------------------------------------------
def tuning_figures() -> None:
    """Trials/s of the shipped Kambara IQV tuning, and the search time until its incumbent is 10 % better
    than the paper's gains (70) on the held-out objective."""
    import tempfile

    from iqv_metrics.tuning import objective as tuning_objective
    from iqv_metrics.tuning import spec as tuning_spec
    from iqv_metrics.tuning import study as tuning_study

    spec = tuning_spec.load_tuning(ROOT / "config/tuning/kambara_iqv.yaml")
    steps = sum(s.steps for s in tuning_spec.run_set(spec.train).scenarios)
    print(
        f"== tuning: {spec.name}, {spec.train.total} runs of {spec.base['duration']:g} s per trial"
        f" ({steps:,} vessel-steps), batches of {spec.batch} =="
    )
    with tempfile.TemporaryDirectory() as tmp:
        with tuning_objective.Evaluator(0) as ev:
            serial = tuning_study.optimise(spec, Path(tmp) / "serial", ev, trials=2 * spec.batch)
        print(
            f"  in-process: {serial.ran} trials in {serial.seconds:.1f} s -> {serial.ran / serial.seconds:.3f}"
            f" trials/s ({serial.ran * steps / serial.seconds:,.0f} vessel-steps/s)"
        )
        stamps: dict[int, float] = {}
        with tuning_objective.Evaluator(2) as ev:
            t0 = time.perf_counter()
            first = tuning_study.optimise(
                spec,
                Path(tmp) / "dask",
                ev,
                trials=serial.ran,
                on_batch=lambda b: stamps.__setitem__(b, time.perf_counter() - t0),
            )
            print(
                f"  2 Dask workers, the same {first.ran} trials: {first.seconds:.1f} s"
                f" -> {first.ran / first.seconds:.3f} trials/s, speed-up {serial.seconds / first.seconds:.2f}x"
            )
            n0 = len(stamps)
            full = tuning_study.optimise(
                spec,
                Path(tmp) / "dask",
                ev,
                resume=True,
                on_batch=lambda b: stamps.__setitem__(n0 + b, time.perf_counter() - t0),
            )
            total = first.seconds + full.seconds
            print(
                f"  2 Dask workers, the whole study: {full.trials} trials in {total:.1f} s"
                f" -> {full.trials / total:.3f} trials/s ({full.trials * steps / total:,.0f} vessel-steps/s;"
                " trials whose runs diverge are shorter)"
            )
            study = tuning_study.load_study(Path(tmp) / "dask", spec.name)

            def heldout_objective(gains: dict[str, float]) -> float:
                records = tuning_study.evaluate_heldout(spec, ev, {"g": gains})["g"]
                return spec.objective.aggregate([r["cost"] for r in records])

            paper = heldout_objective(spec.baseline)
            best, found = float("inf"), None
            for trial in tuning_study.iter_trials(study):  # each new incumbent, in the order the search found it
                if trial.value >= best:
                    continue
                best = trial.value
                held = heldout_objective(spec.gains_of(trial.params))
                if held <= 0.9 * paper:
                    found = (trial.number, held)
                    break
        if found is None:
            print(
                f"  no incumbent of the {full.trials} trials was 10 % better than the paper's gains on the held-out"
                f" objective ({paper:.4g})"
            )
        else:
            number, held = found
            when = stamps[number // spec.batch + 1]
            print(
                f"  10 % better than the paper's gains on the held-out objective ({held:.4g} vs {paper:.4g}):"
                f" trial {number}, after {when:.1f} s of search"
            )


#: GNSS-grade sensors (0.3 m, 0.5 deg, 0.05 m/s) with 90 ms of latency, and everything the model has on top
SENSOR_CASES: dict[str, list[str]] = {
    "ideal, dt 0.03 s": [],
    "GNSS noise": ["sensors={seed: 1, position_noise: 0.3, heading_noise: 0.008727, velocity_noise: 0.05}"],
    "GNSS noise + 90 ms latency": [
        "sensors={seed: 1, position_noise: 0.3, heading_noise: 0.008727, velocity_noise: 0.05, latency: 0.09}"
    ],
    "+ drift, yaw-rate noise, 5 % dropped, dead zone": [
        "sensors={seed: 1, position_noise: 0.3, position_drift: 0.5, heading_noise: 0.008727, velocity_noise: 0.05, "
        "yaw_rate_noise: 0.01, latency: 0.09, dropout: 0.05}",
        "actuators={deadband_tau_u: 1.0, deadband_tau_r: 0.2}",
    ],
    "ideal, dt 0.01 s": ["dt=0.01"],
    "20 Hz control on dt 0.01 s, GNSS + 100 ms": [
        "dt=0.01",
        "control_period=0.05",
        "sensors={seed: 1, position_noise: 0.3, heading_noise: 0.008727, velocity_noise: 0.05, latency: 0.1}",
    ],
}


def sensor_figures() -> None:
    """The loop's imperfections: what they cost the engine and the kernel, and what they do to the tracking."""
    import numpy as np

    from iqv_metrics.offline import batch
    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario

    print("== the loop's imperfections (sensors, control_period, actuators): 500 s Kambara cycloid, variable f_E ==")
    batch.warm_up()
    kernel = batch.disabled_reason() is None
    for name, sets in SENSOR_CASES.items():
        sc = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", sets)
        result = run(sc)
        # a diverged run stops there (the engine and the kernel alike): count the steps taken
        steps = sc.steps if result.ok else int(round((result.diverged_at or 0.0) / sc.dt))
        engine_s = best_of(functools.partial(run, sc), 2)
        line = f"  {name}: engine {steps / engine_s:,.0f} steps/s"
        if kernel:
            one = batch.pack([sc])
            many = batch.pack([sc] * 200)
            one_s = best_of(functools.partial(batch.run_packed, one, threads=1), 3)
            many_s = best_of(functools.partial(batch.run_packed, many, threads=2), 2)
            line += f", kernel {steps / one_s / 1e6:.2f} M steps/s"
            line += f" (200 runs on 2 threads: {200 * steps / many_s / 1e6:.2f})"
        if not result.ok:
            print(line + f"; diverged at t = {result.diverged_at:g} s")
            continue
        after = result.series["t"] >= 20.0
        rms = float(np.sqrt(np.mean(result.series["x_E"][after] ** 2 + result.series["y_E"][after] ** 2)))
        yaw = float(np.mean(np.abs(result.series["tau_r"][after])))
        line += f"; true RMS after 20 s {rms:.3f} m, mean |tau_r| {yaw:.2f} N m"
        print(line)


def kernel_reference_figures() -> None:
    """The batch kernel beside a reference kernel of the same closed loop (tools/kernel_reference.py: written
    from the paper's equations, not from the project's functions), on the same 1,000 runs at the same time."""
    import tempfile

    from iqv_metrics.campaigns.spec import load_campaign
    from iqv_metrics.offline import batch

    print(
        "== kernel-reference: the batch kernel beside a reference kernel of the same closed loop, 1,000 runs of the "
        "500 s Kambara cycloid, the paper's disturbance, plant +-10 %, 2 threads, alternating =="
    )
    reason = batch.disabled_reason()
    if reason:
        print(f"  batch kernel unavailable here: {reason}")
        return
    sys.path.insert(0, str(ROOT / "tools"))
    import kernel_reference

    with tempfile.TemporaryDirectory() as tmp:
        c = load_campaign(_campaign_file(Path(tmp) / "shared.yaml", "shared", 1000, 3))
        scenarios = [c.scenario(i)[0] for i in range(1000)]
    kernel_reference.figures(scenarios, _load)


SECTIONS: dict[str, Callable[[], None]] = {
    "offline": offline_figures,
    "nodes": node_set_figures,
    "recording": recording_figures,
    "intruder": intruder_figures,
    "flood": flood_figures,
    "campaign": campaign_figures,
    "campaign-path": campaign_path_figures,
}
SECTIONS["tuning"] = tuning_figures
SECTIONS["sensors"] = sensor_figures
SECTIONS["kernel-reference"] = kernel_reference_figures


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    runs: list[Callable[[], None]] = []
    for arg in names:
        name, _, options = arg.partition(":")
        if name not in SECTIONS:
            print(f"benchmark: unknown section {name!r}; expected one of {', '.join(SECTIONS)}", file=sys.stderr)
            return 2
        if not options:
            runs.append(SECTIONS[name])
            continue
        if name != "flood":
            print(f"benchmark: section {name!r} takes no options ({arg!r})", file=sys.stderr)
            return 2
        inputs = tuple(options.split(","))
        bad = [i for i in inputs if i not in FLOOD_INPUTS]
        if bad:
            print(f"benchmark: flood input {bad[0]!r}: expected some of {', '.join(FLOOD_INPUTS)}", file=sys.stderr)
            return 2
        runs.append(functools.partial(flood_figures, inputs))
    for run in runs:
        run()
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
