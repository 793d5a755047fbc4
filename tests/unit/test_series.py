"""series.by_stamp: the rule every recorded stream goes through (the first message of a stamp kept, the
repeats and the undecodable counted)."""

from __future__ import annotations

import pytest

from iqv_metrics.evaluation.series import by_stamp


def _decode(msg: tuple[int, float]) -> tuple[int, float]:
    ns, value = msg
    if value != value:  # NaN: what decode_odometry refuses
        raise ValueError("non-finite")
    return ns, value


def test_the_first_message_of_a_stamp_is_kept_and_repeats_and_refusals_are_counted() -> None:
    messages = [(0, 1.0), (30, 2.0), (0, 9.0), (60, float("nan")), (30, 8.0), (90, 4.0)]
    values, duplicates, rejected = by_stamp(messages, _decode)
    assert values == {0: 1.0, 30: 2.0, 90: 4.0}
    assert list(values) == [0, 30, 90]  # in arrival order
    assert (duplicates, rejected) == (2, 1)


def test_a_refused_message_does_not_claim_its_stamp() -> None:
    values, duplicates, rejected = by_stamp([(0, float("nan")), (0, 5.0)], _decode)
    assert values == {0: 5.0} and (duplicates, rejected) == (0, 1)


def test_only_a_refusal_is_counted_any_other_error_is_raised() -> None:
    def broken(msg: object) -> tuple[int, float]:
        raise AttributeError("no header")

    with pytest.raises(AttributeError):
        by_stamp([object()], broken)
