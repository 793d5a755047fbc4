"""Eq. (68)'s indices are finished from the integrands' time means in one place (metrics.finish_metrics):
RMS_e the root of its mean, the indices that do not apply to a controller NaN; the positions are
METRIC_LABELS', which the batch kernel's output row follows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iqv_metrics.evaluation import metrics


def test_finish_takes_the_root_of_the_rms_mean_and_marks_what_does_not_apply() -> None:
    means = np.arange(1.0, metrics.N_METRICS + 1.0)  # 1, 2, ..., 13 in METRIC_LABELS order
    iqv = means.copy()
    metrics.finish_metrics(iqv, True, False)  # IQV: desired velocities, no normalised commands
    cl = means.copy()
    metrics.finish_metrics(cl, False, True)  # CL: the other way round
    labels = list(metrics.METRIC_LABELS)
    rms = labels.index("RMS_e")
    assert iqv[rms] == cl[rms] == math.sqrt(rms + 1.0)
    for k in ("MIA_ue", "MIA_re"):
        assert iqv[labels.index(k)] == labels.index(k) + 1.0 and math.isnan(cl[labels.index(k)])
    for k in ("MIAC_tu_norm", "MIAC_tr_norm"):
        assert math.isnan(iqv[labels.index(k)]) and cl[labels.index(k)] == labels.index(k) + 1.0
    finished = ("RMS_e", "MIA_ue", "MIA_re", "MIAC_tu_norm", "MIAC_tr_norm")
    untouched = [i for i, k in enumerate(labels) if k not in finished]
    assert list(iqv[untouched]) == list(cl[untouched]) == list(means[untouched])


def test_the_kernels_row_follows_the_same_positions() -> None:
    """The batch kernel finishes its metrics with finish_metrics on the first METRIC_LABELS columns of its
    row (offline.layout.OUTPUT_COLUMNS), and sums the times above the limits after them."""
    pytest.importorskip("numba")
    from iqv_metrics.offline import batch_loop, layout

    assert layout.OUTPUT_COLUMNS[: metrics.N_METRICS] == tuple(metrics.METRIC_LABELS)
    assert batch_loop.finish_metrics is metrics.finish_metrics and batch_loop.N_METRICS == metrics.N_METRICS
    assert batch_loop.N_SUMS == metrics.N_METRICS + len(metrics.LIMIT_SIGNALS)


def test_the_kernels_limit_columns_are_the_limit_reports_signals() -> None:
    """limit_report's rows (peak and time above, per signal) in the order of the kernel's limit columns."""
    from iqv_metrics.offline import layout
    from iqv_vessel_sim.model import VesselLimits

    t = np.array([0.0, 1.0, 2.0])
    series = {"t": t, "u": np.array([0.0, 3.0, 0.0]), "v": np.zeros(3), "tau_u": np.zeros(3), "tau_r": np.zeros(3)}
    limits = VesselLimits(u_max=2.0, v_max=1.0, tau_u_max=10.0, tau_r_max=5.0)
    entries = metrics.limit_report(series, limits)
    assert tuple(e.signal for e in entries) == layout.LIMIT_SIGNALS
    assert (entries[0].peak, entries[0].time_above) == (3.0, 1.0)  # |u| = 3 > 2 held over [1, 2)
    assert layout.LIMIT_COLUMNS == tuple(f"{kind}_{s}" for s in layout.LIMIT_SIGNALS for kind in ("peak", "time_above"))
    assert [e.unit for e in entries] == ["m/s", "m/s", "N", "N m"]


def test_the_time_above_a_limit_is_the_held_samples_above_it() -> None:
    """time_above_increment (the kernel's per-step term) summed over uneven stamps is limit_report's time above:
    each sample holds until the next stamp, and counts only when its |value| is strictly above the limit."""
    t = np.array([0.0, 0.5, 2.0, 2.25, 4.0])
    s = np.array([-3.0, 2.0, 2.5, -1.0, 9.0])  # above 2: t in [0, 0.5) and [2, 2.25); the last sample holds nothing
    assert metrics.time_above(s, t, 2.0) == 0.75
    steps = [metrics.time_above_increment(t[i], t[i + 1], float(s[i]), 2.0) for i in range(4)]
    assert steps == [0.5, 0.0, 0.25, 0.0]
    assert metrics.time_above(s, t, 10.0) == 0.0 and metrics.time_above(s[:1], t[:1], 0.0) == 0.0
