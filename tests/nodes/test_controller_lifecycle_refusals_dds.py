"""Lifecycle requests the current state has no transition for, through the real services.

Every lifecycle_msgs/Transition id (and one it does not define), and every rcl label
(and one rcl does not have), that the standard lifecycle graph has no edge for from
unconfigured, inactive, active and finalized, is requested from a controller in its own
process over /iqv_controller/change_state. Each must be answered success = false, leave
the node where it was (get_state), alive, with a warning naming the transition and the
state. The node reaches each state through the valid transitions, and each of the three
shutdown variants leads to finalized, where every request is refused and the node still
stops cleanly on SIGINT (exit 0). Before the guard, the first such request killed the node
(RCLError 'Transition is not registered.', exit 2).
"""

from __future__ import annotations

import shutil
import threading

import pytest
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

from node_harness import ROOT, Probe, fresh_domain, log_text, start, stop, wait_for

T = Transition
UNCONFIGURED = State.PRIMARY_STATE_UNCONFIGURED
INACTIVE = State.PRIMARY_STATE_INACTIVE
ACTIVE = State.PRIMARY_STATE_ACTIVE
FINALIZED = State.PRIMARY_STATE_FINALIZED
STATE_LABELS = {UNCONFIGURED: "unconfigured", INACTIVE: "inactive", ACTIVE: "active", FINALIZED: "finalized"}

# The standard lifecycle graph (design.ros2.org "Managed nodes"), written out here rather than read from rcl:
# from each primary state, the transitions a client may request, their rcl labels and the state each ends in.
GRAPH: dict[int, dict[int, tuple[str, int]]] = {
    UNCONFIGURED: {
        T.TRANSITION_CONFIGURE: ("configure", INACTIVE),
        T.TRANSITION_UNCONFIGURED_SHUTDOWN: ("shutdown", FINALIZED),
    },
    INACTIVE: {
        T.TRANSITION_CLEANUP: ("cleanup", UNCONFIGURED),
        T.TRANSITION_ACTIVATE: ("activate", ACTIVE),
        T.TRANSITION_INACTIVE_SHUTDOWN: ("shutdown", FINALIZED),
    },
    ACTIVE: {T.TRANSITION_DEACTIVATE: ("deactivate", INACTIVE), T.TRANSITION_ACTIVE_SHUTDOWN: ("shutdown", FINALIZED)},
    FINALIZED: {},
}
UNDEFINED_ID = 200  # no lifecycle_msgs constant has it
IDS = {getattr(T, n): n.removeprefix("TRANSITION_").lower() for n in dir(T) if n.startswith("TRANSITION_")}
IDS[UNDEFINED_ID] = "unknown"
LABELS = ("configure", "cleanup", "activate", "deactivate", "shutdown", "no_such_transition")
SHUTDOWN_FROM = {
    UNCONFIGURED: T.TRANSITION_UNCONFIGURED_SHUTDOWN,
    INACTIVE: T.TRANSITION_INACTIVE_SHUTDOWN,
    ACTIVE: T.TRANSITION_ACTIVE_SHUTDOWN,
}


class Lifecycle:
    """Clients of the controller's lifecycle services; every call fails at once if the node process has died."""

    def __init__(self, probe: Probe, proc) -> None:
        self.proc = proc
        node = probe.node
        self.change = node.create_client(ChangeState, "/iqv_controller/change_state")
        self.get = node.create_client(GetState, "/iqv_controller/get_state")
        self.transitions = node.create_client(GetAvailableTransitions, "/iqv_controller/get_available_transitions")
        # wait_for_service sees the request topic matched, not yet the answer's: a first answer can be lost.
        # Each client is asked until it has an answer, with requests that change nothing (an unknown label:
        # refused by rclpy's own handler too).
        warm_up = {
            self.change: ChangeState.Request(transition=Transition(label="no_such_transition")),
            self.get: GetState.Request(),
            self.transitions: GetAvailableTransitions.Request(),
        }
        for client, request in warm_up.items():
            assert client.wait_for_service(30.0), f"{client.srv_name}:\n{log_text(proc)}"
            for _ in range(60):  # 30 s
                if self._call(client, request, 0.5) is not None:
                    break
            else:
                raise AssertionError(f"no answer from {client.srv_name} in 30 s:\n{log_text(proc)}")

    def _call(self, client, request, timeout: float = 10.0):
        """The answer, None after ``timeout`` s; AssertionError at once when the node process has died."""
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        for _ in range(max(1, round(timeout / 0.1))):
            if done.wait(0.1):
                return future.result()
            if self.proc.popen.poll() is not None:
                code = self.proc.popen.returncode
                raise AssertionError(f"the controller died (exit {code}) on {client.srv_name}:\n{log_text(self.proc)}")
        return None

    def _answer(self, client, request):
        answer = self._call(client, request)
        assert answer is not None, f"no answer from {client.srv_name} within 10 s"
        return answer

    def state(self) -> int:
        return self._answer(self.get, GetState.Request()).current_state.id

    def request(self, tid: int = 0, label: str = "") -> bool:
        return self._answer(self.change, ChangeState.Request(transition=Transition(id=tid, label=label))).success

    def available(self) -> set[int]:
        return {
            d.transition.id
            for d in self._answer(self.transitions, GetAvailableTransitions.Request()).available_transitions
        }


def check_refusals(lc: Lifecycle, state: int) -> None:
    """Every id and label the graph has no edge for from ``state``: refused, same state, alive, a warning."""
    name = STATE_LABELS[state]
    assert lc.state() == state
    assert lc.available() == set(GRAPH[state]), f"rcl's table differs from the standard graph in {name}"
    invalid_ids = sorted(set(IDS) - set(GRAPH[state]))
    invalid_labels = [x for x in LABELS if x not in {label for label, _ in GRAPH[state].values()}]
    for tid in invalid_ids:
        assert not lc.request(tid), f"{IDS[tid]} (id {tid}) accepted in {name}"
        assert lc.state() == state, f"{IDS[tid]} (id {tid}) moved the node out of {name}"
    for label in invalid_labels:
        assert not lc.request(T.TRANSITION_CREATE, label), f"label {label!r} accepted in {name}"
        assert lc.state() == state, f"label {label!r} moved the node out of {name}"
    assert lc.proc.popen.poll() is None
    expected = [f"refused lifecycle transition {IDS[tid]} (id {tid}) in state {name}" for tid in invalid_ids]
    expected += [f"refused lifecycle transition '{label}' (by label) in state {name}" for label in invalid_labels]
    wait_for(lambda: all(line in log_text(lc.proc) for line in expected), 5.0, f"a warning for each refusal in {name}")


def go(lc: Lifecycle, state: int, tid: int) -> int:
    """A valid transition of the graph: accepted, and the node is where the graph says."""
    label, goal = GRAPH[state][tid]
    assert lc.request(tid), f"{label} (id {tid}) refused in {STATE_LABELS[state]}:\n{log_text(lc.proc)}"
    assert lc.state() == goal
    return goal


@pytest.mark.timeout(90)
@pytest.mark.parametrize("shutdown_from", [UNCONFIGURED, INACTIVE, ACTIVE], ids=lambda s: STATE_LABELS[s])
def test_invalid_transitions_are_refused_from_every_state(tmp_path, shutdown_from):
    vessel = tmp_path / "boat.yaml"
    shutil.copy(ROOT / "config" / "vessels" / "kambara.yaml", vessel)
    domain = fresh_domain()
    params = {"use_sim_time": False, "autostart": False, "vessel_file": str(vessel), "sample_period": 0.03}
    proc = start("controller", params, tmp_path, domain)
    probe = Probe(domain)
    try:
        lc = Lifecycle(probe, proc)
        state = UNCONFIGURED
        path = [T.TRANSITION_CONFIGURE, T.TRANSITION_ACTIVATE]  # unconfigured -> inactive -> active
        while True:
            check_refusals(lc, state)
            if state == shutdown_from:
                break
            state = go(lc, state, path.pop(0))
        assert go(lc, state, SHUTDOWN_FROM[state]) == FINALIZED
        check_refusals(lc, FINALIZED)
        if shutdown_from == ACTIVE:  # an accepted request still runs the node's own callback (docs: zero wrench)
            assert "shutting down: zero wrench published" in log_text(proc)
    finally:
        alive = proc.popen.poll() is None
        code = stop(proc)
        probe.close()
    assert alive and code == 0, log_text(proc)
