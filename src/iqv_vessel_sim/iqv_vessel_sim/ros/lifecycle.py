"""change_state requests the current lifecycle state has no transition for: refused, not raised.

rclpy's LifecycleNode (Jazzy) hands a ``change_state`` request straight to rcl's state
machine, which raises ``RCLError('... Transition is not registered.')`` for a transition
the current state does not have (activate before configure, configure twice, cleanup
while active, anything once finalized). The error leaves the service callback and stops
the executor: one wrong request killed the node. ``guard_change_state`` puts a check in
front of the service's callback: the request is looked up in the current state's
transitions (rcl's own table, ``available_transitions``); one it does not list is
answered ``success = false`` with a warning naming the transition and the state, and
nothing else happens. A listed one goes on to rclpy's handler unchanged.

As in rclpy and rclcpp, a request with a label is resolved by its label (the id is then
ignored): rcl labels the requestable transitions configure, cleanup, activate,
deactivate and shutdown.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import LifecycleNode

#: lifecycle_msgs/Transition id -> its constant's name without TRANSITION_, lower case (activate, active_shutdown)
TRANSITION_NAMES: dict[int, str] = {
    getattr(Transition, name): name.removeprefix("TRANSITION_").lower()
    for name in dir(Transition)
    if name.startswith("TRANSITION_") and isinstance(getattr(Transition, name), int)
}

#: rcl's description of one transition: (id, label, start id, start label, goal id, goal label)
TransitionDescription = tuple[int, str, int, str, int, str]


def transition_name(transition_id: int) -> str:
    """The lifecycle_msgs name of a transition id ("unknown" for an id lifecycle_msgs does not define)."""
    return TRANSITION_NAMES.get(transition_id, "unknown")


def refusal(
    state: tuple[int, str], available: Sequence[TransitionDescription], transition_id: int, label: str = ""
) -> str | None:
    """Why a change_state request cannot run from ``state`` (id, label), or None if ``available`` has it."""
    if label:
        if any(t[1] == label for t in available):
            return None
        what = f"'{label}' (by label)"
    else:
        if any(t[0] == transition_id for t in available):
            return None
        what = f"{transition_name(transition_id)} (id {transition_id})"
    options = ", ".join(f"{transition_name(t[0])} (id {t[0]}, label '{t[1]}')" for t in available) or "none"
    return (
        f"refused lifecycle transition {what} in state {state[1]}: not a transition from there (available: {options})"
    )


def guard_change_state(node: LifecycleNode) -> None:
    """Refuse, with success = false and a warning, the change_state requests the current state cannot take."""
    service = node._service_change_state
    forward: Callable[[Any, Any], Any] = service.callback
    machine = node._state_machine

    def on_change_state(request: ChangeState.Request, response: ChangeState.Response) -> ChangeState.Response:
        why = refusal(
            machine.current_state, machine.available_transitions, request.transition.id, request.transition.label
        )
        if why is None:
            return forward(request, response)
        node.get_logger().warning(why)
        response.success = False
        return response

    service.callback = on_change_state
