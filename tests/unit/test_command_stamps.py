"""Stamp plausibility of the thrust allocator's commands (pure): no stamp can lock the commander out."""

from __future__ import annotations

import pytest

from iqv_controller.command_stamps import CommandStamps

S = 1_000_000_000  # ns per s
NOW = 1_800_000_000 * S  # a wall clock reading
TEN_YEARS = 10 * 365 * 86_400 * S


def test_a_future_stamp_is_dropped_and_counted_and_the_commander_goes_on():
    g = CommandStamps(max_future_stamp=60.0)
    assert g.admit(NOW, NOW) == (True, None)
    ok, why = g.admit(NOW + TEN_YEARS, NOW)
    assert not ok and why is not None and "after the node clock" in why and "max_future_stamp 60.0 s" in why
    assert [g.admit(NOW + k * S // 10, NOW + k * S // 10)[0] for k in range(1, 21)] == [True] * 20
    assert g.stats == {"future_commands": 1, "out_of_order": 0, "stamp_resets": 0}


def test_within_max_future_stamp_is_accepted():
    g = CommandStamps(max_future_stamp=60.0)
    assert g.admit(NOW + 59 * S, NOW)[0] and not g.admit(NOW + 61 * S, NOW + 0)[0]


def test_without_a_clock_a_future_outlier_costs_at_most_reset_after_minus_one_commands():
    """use_sim_time and no /clock: the clock reads 0 and cannot judge the stamp. The outlier gets in,
    the commander's next two commands are out of order, the third starts the new time base."""
    g = CommandStamps(max_future_stamp=60.0, reset_after=3)
    assert g.admit(5 * S, 0)[0]
    assert g.admit(5 * S + TEN_YEARS, 0)[0]
    results = [g.admit((6 + k) * S, 0) for k in range(20)]
    assert [ok for ok, _ in results] == [False, False] + [True] * 18
    assert "out of order" in (results[0][1] or "") and "new time base" in (results[2][1] or "")
    assert g.stats == {"future_commands": 0, "out_of_order": 2, "stamp_resets": 1} and g.last == 25 * S


def test_a_single_old_command_is_dropped_and_the_stream_goes_on():
    g = CommandStamps(max_future_stamp=60.0)
    assert g.admit(10 * S, NOW)[0]
    ok, why = g.admit(9 * S, NOW)
    assert not ok and "older than the last command's 10.000000 s" in (why or "")
    assert g.admit(10 * S, NOW)[0] and g.admit(11 * S, NOW)[0]  # the same stamp again is not out of order
    assert g.stats["out_of_order"] == 1 and g.stats["stamp_resets"] == 0


def test_old_stamps_that_do_not_go_forward_never_reset():
    """Replayed old commands (each older than the one before, or jumping around) are no time base."""
    g = CommandStamps(max_future_stamp=60.0, reset_after=3)
    assert g.admit(100 * S, NOW)[0]
    for stamp in (50, 40, 45, 30, 20, 25, 10):
        assert not g.admit(stamp * S, NOW)[0]
    assert g.last == 100 * S and g.stats["stamp_resets"] == 0


@pytest.mark.parametrize(
    "kwargs, field",
    [({"max_future_stamp": 0.0}, "max_future_stamp"), ({"max_future_stamp": 1.0, "reset_after": 0}, "reset_after")],
)
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CommandStamps(**kwargs)
