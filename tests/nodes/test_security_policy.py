"""SROS2 set-up: the shipped permissions (config/security/iqv_policy.xml, explained in docs/security.md)
match the topics and services each node really uses, read from the graph of a running node set, and
iqv-experiment passes ROS_SECURITY_* and the enclaves through to the nodes."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from iqv_metrics.nodeset import cli as nodeset_cli
from iqv_metrics.nodeset import processes

from node_harness import ROOT, experiment_on, fresh_domain, log_text, node_env, wait_exit, wait_for

POLICY = ROOT / "config" / "security" / "iqv_policy.xml"
ENCLAVE_ROOT = "/iqv"


def resolve(name: str, ns: str, node: str) -> str:
    if name.startswith("/"):
        return name
    base = "" if ns in ("", "/") else ns.rstrip("/")
    if name.startswith("~"):
        return f"{base}/{node}/{name[1:].lstrip('/')}"
    return f"{base}/{name}"


def read_policy() -> dict[str, dict[str, set[str]]]:
    """{node name: {'pub', 'sub', 'srv': fully qualified names}}, and the enclave path is /iqv/<node>."""
    out: dict[str, dict[str, set[str]]] = {}
    for enclave in ET.parse(POLICY).getroot().iter("enclave"):
        for prof in enclave.iter("profile"):
            node, ns = prof.get("node"), prof.get("ns", "/")
            assert node is not None, prof.attrib
            assert enclave.get("path") == f"{ENCLAVE_ROOT}/{node}", enclave.get("path")
            perms = out.setdefault(node, {"pub": set(), "sub": set(), "srv": set()})
            for group in prof.iter("topics"):
                key = "pub" if group.get("publish") == "ALLOW" else "sub" if group.get("subscribe") == "ALLOW" else None
                assert key, group.attrib
                perms[key] |= {resolve((t.text or "").strip(), ns, node) for t in group.iter("topic")}
            for group in prof.iter("services"):
                assert group.get("reply") == "ALLOW", group.attrib
                perms["srv"] |= {resolve((s.text or "").strip(), ns, node) for s in group.iter("service")}
    return out


@pytest.mark.full  # ~20 s: a whole node set and its graph settling
def test_documented_permissions_match_the_running_node_set(tmp_path):
    policy = read_policy()
    assert set(policy) == {"vessel_sim", "trajectory", "iqv_controller", "recorder", "iqv_experiment"}
    # with a sensor model, so that the simulator's odom_true (the state beside the measured odom) is in the graph
    sets = ["duration=600", "sensors={position_noise: 0.1, seed: 7}"]
    exp = experiment_on(
        ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml",
        sets,
        tmp_path,
        record=True,
        enclave_root=ENCLAVE_ROOT,
        param_overrides={"trajectory": {"publish_path": True}},
    )  # its default
    exp.open()
    try:
        exp.start("recorder")
        assert exp.wait_for_subscribers("controller/internals", 1)  # recorder_node: the run's one recorder
        for key in ("sim", "trajectory", "controller"):
            exp.start(key)
        for key, proc in exp.processes.items():
            name = processes.NODES[key][2]
            i = proc.command.index("--enclave")
            assert proc.command[i + 1] == f"{ENCLAVE_ROOT}/{name}", proc.command
        sim = processes.NODES["sim"][2]
        wait_for(lambda: float((exp._watch().diagnostics_of(sim) or {}).get("t", 0)) > 0, 60.0, "the run under way")
        node = exp._ros_node

        def graph() -> dict[str, dict[str, set[str]]]:
            out = {}
            for name, ns in node.get_node_names_and_namespaces():
                out[name] = {
                    "pub": {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)},
                    "sub": {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)},
                    "srv": {t for t, _ in node.get_service_names_and_types_by_node(name, ns)},
                }
            return out

        try:  # discovery fills the graph in over a moment: poll, then compare once more with a diff
            wait_for(lambda: graph() == policy, 15.0, "the graph to equal the policy", poll=0.2)
        except AssertionError:
            pass
        seen = graph()
        diff = {
            n: {
                k: {
                    "undocumented": sorted(seen.get(n, {}).get(k, set()) - policy[n][k]),
                    "unused": sorted(policy[n][k] - seen.get(n, {}).get(k, set())),
                }
                for k in policy[n]
            }
            for n in policy
        }
        # a recorded run reads its series from recorder_node's file: the experiment's process subscribes
        # /diagnostics only; the streams are permitted for a run without recorder_node (--no-record)
        in_process = {"/odom", "/odom_true", "/controller/internals"}
        unused = diff["iqv_experiment"]["sub"]["unused"]
        diff["iqv_experiment"]["sub"]["unused"] = sorted(set(unused) - in_process)
        diff = {n: {k: v for k, v in d.items() if v["undocumented"] or v["unused"]} for n, d in diff.items()}
        diff = {n: d for n, d in diff.items() if d}
        assert not diff and set(seen) == set(policy), (diff, sorted(seen))
    finally:
        exp.close()


def test_security_variables_and_the_enclave_reach_the_node(tmp_path):
    """With security enabled, a node looks for its enclave in the keystore (here empty: rcl refuses to
    start and names the enclave directory it expected)."""
    env = node_env(fresh_domain())
    keystore = tmp_path / "keystore"
    keystore.mkdir()
    env.update(ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce", ROS_SECURITY_KEYSTORE=str(keystore))
    package, exe, name = processes.NODES["trajectory"]
    proc = processes.start_node(
        "trajectory",
        package,
        exe,
        None,
        tmp_path / "trajectory.log",
        env,
        processes.enclave_arguments(ENCLAVE_ROOT, name),
    )
    assert wait_exit(proc, 30.0) != 0
    assert f"{keystore}/enclaves/iqv/trajectory" in log_text(proc), log_text(proc)


@pytest.mark.parametrize(
    "root, env, field",
    [
        ("iqv", {}, "--enclave-root"),
        ("/", {}, "--enclave-root"),
        (None, {"ROS_SECURITY_ENABLE": "true"}, "ROS_SECURITY_KEYSTORE"),
        (
            None,
            {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_KEYSTORE": "/k", "ROS_SECURITY_STRATEGY": "enforce"},
            "ROS_SECURITY_STRATEGY",
        ),
    ],
)
def test_bad_security_settings_are_named(root, env, field):
    with pytest.raises(ValueError, match=field):
        processes.check_security(root, env)


def test_cli_exits_2_on_a_bad_enclave_root(capsys, tmp_path):
    assert (
        nodeset_cli.main(
            [
                str(ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml"),
                "--enclave-root",
                "iqv",
                "--no-record",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "--enclave-root" in capsys.readouterr().err
