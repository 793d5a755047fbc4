"""metrics.mean: sample, the paper-compatibility reading of the indices (the plain mean over the samples)."""

from __future__ import annotations

import numpy as np
import pytest

from iqv_metrics.evaluation.metrics import METRIC_MEANS, compute_metrics
from iqv_metrics.offline import batch
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import METRICS, load_scenario
from iqv_vessel_sim.model import kinetic_energy


def _series() -> dict[str, np.ndarray]:
    """Uneven stamps and a spike at t = 0 (where the trapezoid and the sample mean differ most)."""
    t = np.array([0.0, 0.5, 0.6, 2.0, 2.5])
    rng = np.random.default_rng(3)
    s = {k: rng.normal(size=t.size) for k in ("u", "v", "r", "x_E", "y_E", "psi_e", "x_e", "y_e", "zeta_1d")}
    s["zeta_3d"] = rng.normal(size=t.size)
    s["tau_u_applied"] = np.array([3.2e4, 10.0, -5.0, 2.0, 1.0])
    s["tau_r_applied"] = rng.normal(size=t.size)
    s["t"] = t
    return s


def test_sample_mean_is_the_plain_mean_of_the_samples() -> None:
    vessel = load_scenario("sirene_linear_const.yaml").vessel
    s = _series()
    m = compute_metrics(s, vessel, mean="sample")
    assert m["MIA_xE"] == pytest.approx(np.mean(np.abs(s["x_E"])))
    assert m["MIA_ue"] == pytest.approx(np.mean(np.abs(s["u"] - s["zeta_1d"])))
    assert m["MIAC_tu"] == pytest.approx(np.mean(np.abs(s["tau_u_applied"])))
    assert m["RMS_e"] == pytest.approx(np.sqrt(np.mean(s["x_E"] ** 2 + s["y_E"] ** 2)))
    assert m["Km"] == pytest.approx(np.mean(kinetic_energy(vessel, s["u"], s["v"], s["r"])))
    trap = compute_metrics(s, vessel)
    dt = np.diff(s["t"])
    a = np.abs(s["tau_u_applied"])
    assert trap["MIAC_tu"] == pytest.approx(np.sum(0.5 * (a[1:] + a[:-1]) * dt) / 2.5)  # the default is unchanged
    assert m["MIAC_tu"] > 1.5 * trap["MIAC_tu"]  # the 32 kN sample at t = 0: full weight, not half a step's


def test_bad_mean_is_an_error_naming_the_key() -> None:
    with pytest.raises(ValueError, match="metrics.mean: expected one of trapezoid, sample"):
        compute_metrics(_series(), load_scenario("sirene_linear_const.yaml").vessel, mean="median")
    with pytest.raises(ValueError, match="metrics.mean: expected one of trapezoid, sample, got 'median'"):
        load_scenario("sirene_linear_const.yaml", ["metrics.mean=median"])
    with pytest.raises(ValueError, match="metrics.average: unknown key"):
        load_scenario("sirene_linear_const.yaml", ["metrics.average=sample"])


def test_the_scenario_block_offers_what_the_metrics_compute() -> None:
    assert METRICS["mean"].choices == METRIC_MEANS
    assert METRICS["mean"].default == METRIC_MEANS[0] == "trapezoid"


def test_engine_honours_the_scenario_key() -> None:
    sets = ["coupling=continuous", "duration=20"]
    default = run(load_scenario("sirene_linear_const.yaml", sets))
    sc = load_scenario("sirene_linear_const.yaml", sets + ["metrics={mean: sample}"])
    assert sc.metrics_mean == "sample"
    sample = run(sc)
    for key, value in compute_metrics(sample.series, sc.vessel, sc.current, mean="sample").items():
        assert sample.metrics[key] == value, key
    assert sample.metrics["MIAC_tu"] > 1.05 * default.metrics["MIAC_tu"]  # the t = 0 spike weighs more
    assert sample.metrics["MIA_xE"] == pytest.approx(default.metrics["MIA_xE"], rel=0.02)


def test_batch_kernel_leaves_the_sample_mean_to_the_engine() -> None:
    sc = load_scenario("sirene_linear_const.yaml", ["metrics.mean=sample"])
    reason = batch.unsupported(sc)
    assert reason is not None and ("metrics.mean" in reason or reason == batch.disabled_reason())
