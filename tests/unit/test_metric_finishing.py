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
    """The batch kernel writes its metrics by these positions (offline.layout.METRIC_COLUMNS)."""
    pytest.importorskip("numba")
    from iqv_metrics.offline import batch_loop, layout

    assert layout.METRIC_COLUMNS == tuple(metrics.METRIC_LABELS)
    assert batch_loop.N_METRICS == metrics.N_METRICS
    for name in ("RMS_E", "MIA_UE", "MIA_RE", "MIAC_TU_NORM", "MIAC_TR_NORM"):
        assert getattr(batch_loop, name) == getattr(metrics, name), name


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
