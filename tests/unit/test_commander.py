"""The one-commander policy (pure): graph observations, sequence numbers, matched counts.

Rule under test (iqv_vessel_sim.commander): commands are accepted while they come as one increasing
sequence of publication numbers; a publisher that is on the topic but silent changes nothing; two
interleaved sequences are refused until the graph shows one publisher again.
"""

from __future__ import annotations

from iqv_vessel_sim.commander import CommanderPolicy, Endpoint, fully_qualified

CTRL = Endpoint("/iqv_controller", bytes.fromhex("01" * 16))
CTRL2 = Endpoint("/iqv_controller", bytes.fromhex("02" * 16))  # the same node restarted: a new GID
INTRUDER = Endpoint("/intruder", bytes.fromhex("03" * 16))
OTHER = Endpoint("/other", bytes.fromhex("04" * 16))


def commanded() -> CommanderPolicy:
    p = CommanderPolicy()
    assert p.observe_graph([CTRL]) == [f"commander: {CTRL.describe()}"]
    return p


def test_commands_before_the_graph_shows_their_publisher():
    p = CommanderPolicy()
    assert p.admit(1, 1) == (True, None) and p.admit(2, 1)[0]  # the graph lags the match: one sequence
    assert not p.contested and p.commander is None
    q = CommanderPolicy(expected_node="/iqv_controller")
    assert q.admit(1, 1) == (False, None) and not q.contested  # the expected node not yet seen


def test_one_publisher_with_increasing_sequence_numbers_is_accepted():
    p = commanded()
    assert [p.admit(s, 1)[0] for s in (1, 2, 3, 7, 8)] == [True] * 5  # gaps (lost messages) are fine
    assert not p.contested and p.commander == CTRL


def test_a_silent_second_publisher_changes_nothing():
    """Before, its mere presence refused every command: the lockstep run never started."""
    p = commanded()
    assert p.admit(1, 1)[0]
    events = p.observe_graph([CTRL, INTRUDER])
    assert not p.contested and "2 publishers on wrench_cmd" in events[0] and "/intruder" in events[0]
    assert p.observe_graph([CTRL, INTRUDER]) == []  # reported once
    assert [p.admit(s, 2)[0] for s in range(2, 50)] == [True] * 48
    assert p.commander == CTRL and p.contests == 0


def test_a_silent_publisher_there_from_the_start_changes_nothing():
    p = CommanderPolicy()
    p.observe_graph([INTRUDER, CTRL])  # which one commands is not known: the sequence decides
    assert p.commander is None and not p.contested
    assert [p.admit(s, 2)[0] for s in range(1, 30)] == [True] * 29


def test_two_interleaved_sequences_are_refused_until_one_publisher_is_left():
    p = commanded()
    assert p.admit(100, 1)[0]
    p.observe_graph([CTRL, INTRUDER])
    assert p.admit(101, 2)[0]
    ok, reason = p.admit(1, 2)  # the intruder's first command: its writer numbers from 1
    assert not ok and reason is not None and "from 101 to 1" in reason and "two interleaved" in reason
    assert not p.admit(102, 2)[0] and not p.admit(2, 2)[0]  # nobody can tell the two apart: both refused
    assert p.observe_graph([CTRL, INTRUDER]) == [] and p.contested  # both still there: still refused
    events = p.observe_graph([CTRL])
    assert not p.contested and "accepting commands" in events[-1]
    assert p.admit(5, 1)[0]  # a fresh baseline after the contest
    assert p.contests == 1


def test_commands_received_during_a_contest_are_refused_after_it_ends():
    """In lockstep the intruder and the commander answer the same odometry stamp: when the contest ends
    with the intruder's answer still queued, it was read first and applied, once in a while (a flaky
    node test caught it). The reception timestamps fence off what came before the contest's end."""
    ms = 1_000_000
    p = commanded()
    assert p.admit(100, 1, 1 * ms)[0]
    p.observe_graph([CTRL, INTRUDER], 2 * ms)
    assert not p.admit(1, 2, 3 * ms)[0] and p.contested
    assert not p.admit(101, 2, 4 * ms)[0]
    p.observe_graph([CTRL], 10 * ms)  # the intruder has left: contest over at 10 ms
    assert not p.contested
    assert not p.admit(7, 1, 9 * ms)[0]  # the intruder's queued answer, received at 9 ms
    assert not p.contested and p.fenced == 1 and "was contested" in p.refusal()
    assert not p.admit(102, 1, 10 * ms)[0]  # the commander's answer from the same moment: refused too
    assert p.admit(103, 1, 11 * ms)[0]  # the next one, from after the contest
    assert p.admit(104, 1, 10 * ms)[0]  # the fence has done its work (a clock step back refuses nothing)
    assert p.fenced == 2 and p.contests == 1


def test_without_reception_timestamps_there_is_no_fence():
    p = commanded()
    assert p.admit(100, 1)[0]
    p.observe_graph([CTRL, INTRUDER], 2)
    assert not p.admit(1, 2, 0)[0]
    p.observe_graph([CTRL], 10)
    assert p.admit(5, 1, 0)[0] and p.admit(6, 1, None)[0] and p.fenced == 0


def test_an_intruder_numbering_ahead_wins_at_most_one_command():
    p = commanded()
    assert p.admit(100, 2)[0]
    assert p.admit(5000, 2)[0]  # a writer that published 5000 messages before it matched: not yet visible
    ok, reason = p.admit(101, 2)  # the commander's next one shows the second sequence
    assert not ok and reason is not None and "from 5000 to 101" in reason
    assert not p.admit(5001, 2)[0]


def test_a_repeated_number_is_a_second_sequence():
    p = commanded()
    assert p.admit(7, 1)[0]
    assert not p.admit(7, 1)[0] and p.contested


def test_without_sequence_numbers_a_second_matched_publisher_is_refused():
    p = commanded()
    assert p.admit(0, 1)[0] and p.admit(None, 1)[0] and p.admit(0, 1)[0]
    ok, reason = p.admit(None, 2)
    assert not ok and reason is not None and "no sequence numbers" in reason
    p.observe_graph([CTRL])
    assert p.admit(None, 1)[0]


def test_a_restarted_controller_becomes_the_commander():
    p = commanded()
    assert p.admit(500, 1)[0]
    assert not p.admit(1, 1)[0]  # the new writer starts at 1: refused until the graph names it
    events = p.observe_graph([CTRL2])
    assert p.commander == CTRL2 and any("commander" in e for e in events) and not p.contested
    assert p.admit(2, 1)[0]


def test_expected_node_must_be_on_the_topic():
    p = CommanderPolicy(expected_node="/iqv_controller")
    events = p.observe_graph([INTRUDER])
    assert not p.contested and "the commander /iqv_controller is not on wrench_cmd" in events[0]
    ok, reason = p.admit(1, 1)  # the other node commands: a contest
    assert not ok and reason is not None and "while the commander /iqv_controller is not on it" in reason
    p.observe_graph([CTRL])
    assert not p.contested and p.admit(1, 1)[0] and p.commander == CTRL
    q = CommanderPolicy(expected_node="/iqv_controller")
    q.observe_graph([CTRL, INTRUDER])  # the commander and a silent other node: its one sequence accepted
    assert not q.contested and q.admit(1, 2)[0] and q.admit(2, 2)[0]
    r = CommanderPolicy(expected_node="/iqv_controller")
    r.observe_graph([INTRUDER, OTHER])
    assert not r.contested and not r.admit(1, 2)[0] and r.contested


def test_expected_node_after_a_silent_other_node():
    """A silent other node on the topic before the commander is no contest: the commander's commands
    are accepted once it is there."""
    p = CommanderPolicy(expected_node="/iqv_controller")
    p.observe_graph([INTRUDER])
    assert not p.contested
    p.observe_graph([INTRUDER, CTRL])
    assert [p.admit(s, 2)[0] for s in range(1, 10)] == [True] * 9 and not p.contested
    p.observe_graph([INTRUDER])  # the commander gone: refused again, no contest while nobody commands
    assert not p.contested and not p.admit(None, 1)[0] and p.contested


def test_commander_leaving_resets():
    p = commanded()
    assert p.admit(9, 1)[0]
    assert "left" in p.observe_graph([])[0]
    assert p.commander is None and p.admit(1, 1)[0]  # a fresh baseline: the next publisher numbers from 1
    p = commanded()
    p.observe_graph([CTRL, INTRUDER])
    assert any("left" in e for e in p.observe_graph([CTRL2, INTRUDER]))  # the known commander gone
    assert p.commander is None


def test_a_node_name_not_yet_in_the_graph():
    unnamed = Endpoint("", CTRL.gid)
    p = CommanderPolicy()
    p.observe_graph([unnamed])  # without an expected node the endpoint is enough
    assert p.admit(1, 1)[0]
    p.observe_graph([CTRL])
    assert p.commander == CTRL and p.admit(2, 1)[0]  # same endpoint: no new baseline, name filled in
    q = CommanderPolicy(expected_node="/iqv_controller")
    assert q.observe_graph([unnamed]) == [] and not q.contested and q.commander is None
    assert not q.admit(1, 1)[0]
    q.observe_graph([CTRL])
    assert q.admit(1, 1)[0]


def test_fully_qualified_names_from_the_graph():
    assert fully_qualified("/", "iqv_controller") == "/iqv_controller"
    assert fully_qualified("/boat/", "ctrl") == "/boat/ctrl"
    assert fully_qualified("_NODE_NAMESPACE_UNKNOWN_", "x") == "" == fully_qualified("/", "_NODE_NAME_UNKNOWN_")


def test_a_command_before_the_first_look_is_judged_after_one_look():
    """admit_or_look: no judgement yet -> one look at the graph, then the verdict on what it showed."""
    looks: list[int] = []
    q = CommanderPolicy(expected_node="/iqv_controller")
    assert q.admit_or_look(1, lambda: 1, lambda: looks.append(len(q.observe_graph([CTRL])))) and looks == [1]
    assert q.commander == CTRL
    r = CommanderPolicy(expected_node="/iqv_controller")  # the look shows another node commanding: refused
    assert not r.admit_or_look(1, lambda: 1, lambda: looks.append(len(r.observe_graph([INTRUDER]))))
    assert len(looks) == 2 and r.admit_or_look(2, lambda: 1, lambda: looks.append(0)) is False
    assert r.contested and len(looks) == 2  # a contest is a verdict: no further look


def test_a_judged_command_takes_no_look():
    p = commanded()
    assert p.admit_or_look(1, lambda: 1, lambda: (_ for _ in ()).throw(AssertionError("looked")))
    p.admit(5, 1)
    assert not p.admit_or_look(3, lambda: 1, lambda: (_ for _ in ()).throw(AssertionError("looked")))
    assert p.contested
