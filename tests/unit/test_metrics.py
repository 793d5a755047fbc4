"""Metrics of eq. (68) on signals with known integrals, even and uneven stamps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from iqv_metrics.evaluation.metrics import (
    METRIC_KEYS,
    REQUIRED_SIGNALS,
    VELOCITY_ERROR_SIGNALS,
    compute_metrics,
    format_metrics_table,
    limit_report,
    mia,
    time_above,
    time_mean,
    trapezoid,
)
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]
KAMBARA = load_vessel(ROOT / "config/vessels/kambara.yaml")


def uneven_grid(n: int, t_end: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.5, 1.5, n)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    return t * t_end / t[-1]


def test_trapezoid_exact_for_linear_signals_on_uneven_stamps() -> None:
    t = uneven_grid(500, 10.0)
    assert trapezoid(3.0 * t + 2.0, t) == pytest.approx(1.5 * 100 + 20.0, rel=1e-12)


def test_mia_of_sine_over_whole_periods() -> None:
    """mean |sin| over whole periods = 2/pi."""
    t = uneven_grid(20000, 20 * math.pi, seed=1)
    assert mia(np.sin(t), t) == pytest.approx(2 / math.pi, rel=1e-5)


def test_rms_and_kinetic_energy_closed_forms() -> None:
    t = np.linspace(0.0, 2 * math.pi, 20001)
    n = len(t)
    series = {
        "t": t,
        "u": np.full(n, 0.5),
        "v": np.zeros(n),
        "r": np.full(n, 0.1),
        "x_E": np.cos(t),
        "y_E": np.sin(t),
        "psi_e": np.full(n, -0.2),
        "x_e": np.zeros(n),
        "y_e": np.ones(n),
        "zeta_1d": np.full(n, 0.25),
        "zeta_3d": np.zeros(n),
        "tau_u_applied": np.full(n, -7.0),
        "tau_r_applied": 2 * np.sin(t),
    }
    m = compute_metrics(series, KAMBARA)
    assert m["RMS_e"] == pytest.approx(1.0, rel=1e-12)  # x_E^2 + y_E^2 = 1
    assert m["MIA_psie"] == pytest.approx(0.2)
    assert m["MIA_ue"] == pytest.approx(0.25)
    assert m["MIA_re"] == pytest.approx(0.1)
    assert m["MIAC_tu"] == pytest.approx(7.0)
    assert m["MIAC_tr"] == pytest.approx(4 / math.pi, rel=1e-6)
    ke = 0.5 * (KAMBARA.m11 * 0.25 + KAMBARA.m33 * 0.01)
    assert m["Km"] == pytest.approx(ke, rel=1e-12)
    assert set(m) == set(METRIC_KEYS)


def test_metrics_errors() -> None:
    with pytest.raises(ValueError, match="lacks"):
        compute_metrics({"t": np.arange(3.0)}, KAMBARA)
    with pytest.raises(ValueError, match="at least two samples"):
        time_mean(np.array([1.0]), np.array([0.0]))
    t = np.array([0.0, 2.0, 1.0])
    base = {k: np.zeros(3) for k in (*REQUIRED_SIGNALS, *VELOCITY_ERROR_SIGNALS) if k != "t"}  # a complete series
    with pytest.raises(ValueError, match="non-decreasing"):
        compute_metrics({"t": t, **base}, KAMBARA)


def test_time_above_limit() -> None:
    t = np.array([0.0, 1.0, 3.0, 4.0, 4.5])
    s = np.array([0.0, 2.0, -2.0, 0.5, 3.0])
    assert time_above(s, t, 1.0) == pytest.approx(3.0)  # [1, 3) and [3, 4)


def test_limit_report_peaks() -> None:
    t = np.linspace(0, 10, 11)
    series = {"t": t, "u": np.linspace(0, 2, 11), "v": np.zeros(11), "tau_u": np.full(11, 150.0), "tau_r": np.zeros(11)}
    rows = {e.signal: e for e in limit_report(series, KAMBARA.limits)}
    assert rows["u"].peak == pytest.approx(2.0)
    assert rows["u"].time_above == pytest.approx(4.0)  # u > 1 m/s at t = 6..9, each held 1 s
    assert rows["tau_u"].time_above == pytest.approx(10.0)
    assert rows["v"].peak == 0.0


def test_table_layout_has_every_index() -> None:
    text = format_metrics_table({"a": {k: 1.0 for k in METRIC_KEYS}, "b": {}})
    assert text.count("\n") == len(METRIC_KEYS)
    assert "MIAC" in text and "K_m" in text
