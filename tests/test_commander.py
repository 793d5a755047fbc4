"""The one-commander policy (pure): graph observations, matched counts and sequence numbers."""

from __future__ import annotations

from iqv_vessel_sim.sim.commander import CommanderPolicy, Endpoint

CTRL = Endpoint("/iqv_controller", bytes.fromhex("01" * 16))
CTRL2 = Endpoint("/iqv_controller", bytes.fromhex("02" * 16))  # the same node restarted: a new GID
INTRUDER = Endpoint("/intruder", bytes.fromhex("03" * 16))


def commanded() -> CommanderPolicy:
    p = CommanderPolicy()
    assert p.observe_graph([CTRL]) == [f"commander: {CTRL.describe()}"]
    return p


def test_no_commander_before_the_graph_names_one():
    p = CommanderPolicy()
    assert p.admit(1, 1) == (False, None)
    assert not p.contested


def test_one_publisher_with_increasing_sequence_numbers_is_accepted():
    p = commanded()
    assert [p.admit(s, 1)[0] for s in (1, 2, 3, 7, 8)] == [True] * 5  # gaps (lost messages) are fine
    assert not p.contested and p.commander == CTRL


def test_a_second_publisher_in_the_graph_refuses_everything_until_it_is_gone():
    p = commanded()
    assert p.admit(1, 1)[0]
    events = p.observe_graph([CTRL, INTRUDER])
    assert p.contested and "2 publishers on wrench_cmd" in events[0] and "/intruder" in events[0]
    assert p.observe_graph([CTRL, INTRUDER]) == []  # reported once
    assert p.admit(2, 2) == (False, None) and p.admit(3, 1) == (False, None)
    events = p.observe_graph([CTRL])
    assert not p.contested and "accepting commands" in events[-1]
    assert p.admit(1, 1)[0]  # a fresh baseline after the contest
    assert p.contests == 1


def test_a_second_matched_publisher_is_seen_before_the_graph_poll():
    p = commanded()
    assert p.admit(5, 1)[0]
    ok, reason = p.admit(6, 2)
    assert not ok and "2 publishers matched" in reason
    assert not p.admit(7, 1)[0]  # stays contested until a graph observation clears it
    p.observe_graph([CTRL])
    assert p.admit(8, 1)[0]


def test_a_sequence_number_that_does_not_increase_is_a_second_stream():
    p = commanded()
    assert p.admit(100, 1)[0]
    ok, reason = p.admit(3, 1)  # an intruder's stream (it started at 1)
    assert not ok and "from 100 to 3" in reason
    assert not p.admit(101, 1)[0]  # the commander's next one too: nobody can tell them apart
    p.observe_graph([CTRL])
    assert p.admit(102, 1)[0]
    ok, _ = p.admit(102, 1)  # a repeated number is not one writer's stream either
    assert not ok


def test_a_restarted_controller_becomes_the_commander():
    p = commanded()
    assert p.admit(500, 1)[0]
    assert not p.admit(1, 1)[0]  # the new writer starts at 1: refused until the graph names it
    events = p.observe_graph([CTRL2])
    assert p.commander == CTRL2 and any("commander" in e for e in events) and not p.contested
    assert p.admit(2, 1)[0]


def test_expected_node_refuses_any_other_sole_publisher():
    p = CommanderPolicy(expected_node="/iqv_controller")
    events = p.observe_graph([INTRUDER])
    assert p.contested and "not the commander /iqv_controller" in events[0]
    assert not p.admit(1, 1)[0]
    p.observe_graph([CTRL])
    assert p.admit(1, 1)[0] and p.commander == CTRL


def test_commander_leaving_resets():
    p = commanded()
    assert p.admit(9, 1)[0]
    assert "left" in p.observe_graph([])[0]
    assert p.commander is None and not p.admit(10, 1)[0]


def test_no_sequence_numbers_skips_the_stream_check():
    p = commanded()
    assert p.admit(0, 1)[0] and p.admit(None, 1)[0] and p.admit(0, 1)[0]


def test_a_node_name_not_yet_in_the_graph():
    unnamed = Endpoint("", CTRL.gid)
    p = CommanderPolicy()
    p.observe_graph([unnamed])  # without an expected node the endpoint is enough
    assert p.admit(1, 1)[0]
    p.observe_graph([CTRL])
    assert p.commander == CTRL and p.admit(2, 1)[0]  # same endpoint: no new baseline, name filled in
    q = CommanderPolicy(expected_node="/iqv_controller")
    assert q.observe_graph([unnamed]) == [] and not q.contested and q.commander is None
    q.observe_graph([CTRL])
    assert q.admit(1, 1)[0]
