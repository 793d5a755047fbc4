"""A node that rcl refuses to initialise exits 1 with one clear line, not rclpy's traceback.

Security on (Enforce) with a keystore that does not exist: rcl fails inside rclpy.init, before
any node exists; the log must name the enclave directory and the security settings in one line.
With the Permissive strategy rcl runs the node without security: that is said as a warning.
"""

from __future__ import annotations

from iqv_metrics.nodeset import processes

from node_harness import fresh_domain, log_text, node_env, stop, wait_exit, wait_for


def start_secured(key: str, tmp_path, strategy: str) -> tuple[processes.NodeProcess, str]:
    env = node_env(fresh_domain())
    keystore = tmp_path / "no_such_keystore"
    env.update(ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY=strategy, ROS_SECURITY_KEYSTORE=str(keystore))
    package, exe, name = processes.NODES[key]
    proc = processes.start_node(
        key, package, exe, None, tmp_path / f"{name}-{strategy}.log", env, ("--enclave", f"/iqv/{name}")
    )
    return proc, f"{keystore}/enclaves/iqv/{name}"


def test_a_missing_enclave_is_one_line_and_exit_1(tmp_path):
    procs = [start_secured(key, tmp_path, "Enforce") for key in ("sim", "trajectory", "controller")]
    for proc, enclave in procs:
        code = wait_exit(proc, 60.0)
        text = log_text(proc)
        assert code == 1, text
        assert "Traceback" not in text, text
        lines = [ln for ln in text.splitlines() if "cannot start: security:" in ln]
        assert len(lines) == 1, text
        assert enclave in lines[0] and "ROS_SECURITY_STRATEGY='Enforce'" in lines[0], lines[0]


def test_permissive_without_the_enclave_says_it_runs_unsecured(tmp_path):
    """rcl then falls back to no security; in this build that fallback sometimes leaves an invalid context
    and the node cannot be created: either way the log says why, in one line each, without a traceback."""
    proc, enclave = start_secured("trajectory", tmp_path, "Permissive")
    try:
        wait_for(lambda: "running WITHOUT security" in log_text(proc), 30.0, "the warning")
        wait_for(lambda: "windows of" in log_text(proc) or not proc.alive(), 30.0, "the start-up or its failure")
    finally:
        code = stop(proc)
    text = log_text(proc)
    assert enclave in text and "Traceback" not in text, text
    if code != 0:
        fatal = [ln for ln in text.splitlines() if "cannot start:" in ln]
        assert code == 1 and len(fatal) == 1 and "ROS_SECURITY_STRATEGY=Enforce" in fatal[0], text
