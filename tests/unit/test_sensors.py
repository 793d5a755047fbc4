"""The loop's imperfections (iqv_vessel_sim.sim.sensors): the counter-based noise against the normal and
uniform laws, the Gauss-Markov drift against its stationary variance and autocorrelation, latency, dropped
samples, the control period and the dead zone in the engine, and the loader's error paths."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from iqv_metrics.campaigns.run import load_results, run_campaign
from iqv_metrics.campaigns.spec import load_campaign
from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.offline.engine import make_thruster_plant, plant_input, run
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.sim.plant import Plant, deadband
from iqv_vessel_sim.sim.sensors import (
    CH_DROP,
    CH_U,
    CH_X,
    CH_Y,
    SensorStream,
    mul32,
    noise_normal,
    noise_uniform,
    sample_dropped,
    sensor_spec,
)

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml"
N = 8_000


def normals(seed: int, channel: int, n: int = N, start: int = 0) -> np.ndarray:
    return np.array([noise_normal(seed, k, channel) for k in range(start, start + n)])


def test_products_mod_2_32_are_exact() -> None:
    rng = random.Random(5)
    for _ in range(20_000):
        x, c = rng.getrandbits(32), rng.getrandbits(32)
        assert mul32(x, c) == (x * c) & 0xFFFFFFFF
    assert mul32(0xFFFFFFFF, 0xFFFFFFFF) == 1


def test_normals_follow_the_standard_normal_law() -> None:
    w = normals(7, CH_X)
    assert abs(w.mean()) < 4.0 / math.sqrt(N)
    assert abs(w.var() - 1.0) < 5.0 * math.sqrt(2.0 / N)
    assert abs(stats.kurtosis(w, fisher=False) - 3.0) < 0.25
    assert stats.kstest(w, "norm").pvalue > 1e-3
    assert stats.kstest(normals(2**32 - 1, CH_U, start=10**6), "norm").pvalue > 1e-3  # the extreme seed, late


def test_uniforms_are_uniform_on_the_unit_interval() -> None:
    u = np.array([noise_uniform(3, k, 2 * CH_DROP) for k in range(N)])
    assert u.min() >= 0.0 and u.max() < 1.0
    counts, _ = np.histogram(u, bins=20, range=(0.0, 1.0))
    assert stats.chisquare(counts).pvalue > 1e-3


def test_channels_steps_and_seeds_are_independent() -> None:
    bound = 4.0 / math.sqrt(N)
    x, y = normals(7, CH_X), normals(7, CH_Y)
    assert abs(np.corrcoef(x, y)[0, 1]) < bound  # two channels of one step
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < bound  # consecutive steps
    assert abs(np.corrcoef(x, normals(8, CH_X))[0, 1]) < bound  # neighbouring seeds


def test_a_sample_is_a_function_of_seed_step_and_channel_only() -> None:
    a = [noise_normal(11, k, CH_X) for k in (5, 3, 9, 5)]  # any order, any repetition
    assert a[0] == a[3] == noise_normal(11, 5, CH_X)
    assert noise_normal(11, 5, CH_X) != noise_normal(12, 5, CH_X) != noise_normal(11, 5, CH_Y)


def stream(dt: float = 0.1, **cfg: float) -> SensorStream:
    spec = sensor_spec(dict(cfg), dt)
    assert spec is not None
    return SensorStream(spec)


def test_gauss_markov_drift_is_stationary_with_its_autocorrelation() -> None:
    sigma, tau, dt, n = 0.5, 0.5, 0.1, 20_000
    s = stream(dt, seed=4, position_drift=sigma, position_drift_tau=tau)
    drift = np.empty(n)
    for k in range(n):
        s.observe(k, (0.0,) * 6)
        drift[k] = s.measure(k)[0]
    assert abs(drift.std() / sigma - 1.0) < 0.08
    assert abs(drift.mean()) < 0.1 * sigma
    for lag in (1, 5):
        rho = np.corrcoef(drift[:-lag], drift[lag:])[0, 1]
        assert abs(rho - math.exp(-lag * dt / tau)) < 0.06, lag
    first = [stream(dt, seed=i, position_drift=sigma) for i in range(1000)]  # b_0 ~ N(0, sigma^2) already
    b0 = []
    for st in first:
        st.observe(0, (0.0,) * 6)
        b0.append(st.measure(0)[1])
    assert abs(np.std(b0) / sigma - 1.0) < 0.1


def test_latency_delivers_the_state_of_l_steps_before() -> None:
    s = stream(0.1, latency=0.3)  # L = 3, no noise
    got = []
    for k in range(8):
        s.observe(k, (float(k), 2.0 * k, 0.1 * k, 1.0, 0.0, -0.5))
        got.append(s.measure(k)[0])
    assert got == [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]


def test_dropped_samples_repeat_the_last_measurement() -> None:
    p, n = 0.2, N
    dropped = [sample_dropped(9, k, p) for k in range(n)]
    assert not dropped[0]  # the first sample always arrives
    assert abs(sum(dropped) / n - p) < 4.0 * math.sqrt(p * (1 - p) / n)
    s = stream(0.1, seed=9, dropout=p)
    held = None
    for k in range(200):
        s.observe(k, (float(k), 0.0, 0.0, 0.0, 0.0, 0.0))
        x = s.measure(k)[0]
        assert x == (held if dropped[k] else float(k))
        held = x


def test_zero_sigmas_give_the_true_state_exactly() -> None:
    s = stream(0.05, seed=3)
    state = (1.25, -3.5, 3.1, 0.7, -0.02, 0.013)
    s.observe(0, state)
    assert s.measure(0) == state


def test_the_dead_zone_drops_small_commands_only() -> None:
    assert deadband(0.4, 0.5) == 0.0 and deadband(-0.4, 0.5) == 0.0
    assert deadband(0.6, 0.5) == 0.6 and deadband(-7.0, 0.5) == -7.0 and deadband(0.1, 0.0) == 0.1
    sc = load_scenario(BASE, ["actuators={deadband_tau_u: 2.0, deadband_tau_r: 0.5}"])
    assert plant_input(sc, 1.5, 0.6) == (0.0, 0.6)
    assert plant_input(sc, -2.5, -0.4) == (-2.5, 0.0)


def test_a_sensor_block_without_noise_runs_exactly_as_without_one() -> None:
    """The pose errors recomputed from the true pose equal the controller's own when it measures the truth."""
    sets = ["duration=20", "coupling=sampled"]
    ideal = run(load_scenario(BASE, sets))
    same = run(load_scenario(BASE, [*sets, "sensors={seed: 5}"]))
    assert same.metrics == ideal.metrics


def test_control_period_samples_every_m_steps_and_holds_the_command() -> None:
    sc = load_scenario(BASE, ["duration=10", "dt=0.01", "control_period=0.05"])
    r = run(sc)
    assert sc.control_steps == 5 and sc.control_period == pytest.approx(0.05)
    assert np.allclose(np.diff(r.series["t"]), 0.05) and len(r.series["t"]) == 201
    # the 20 Hz controller on the 100 Hz plant is neither the 100 Hz loop nor the 20 Hz loop
    fast = run(load_scenario(BASE, ["duration=10", "dt=0.01"]))
    slow = run(load_scenario(BASE, ["duration=10", "dt=0.05"]))
    assert r.metrics["RMS_e"] not in (fast.metrics["RMS_e"], slow.metrics["RMS_e"])
    assert abs(r.metrics["RMS_e"] - slow.metrics["RMS_e"]) < 0.05 * slow.metrics["RMS_e"]


def test_noise_and_latency_degrade_the_true_tracking() -> None:
    sets = ["duration=40", "plant_saturation=true"]
    ideal = run(load_scenario(BASE, sets)).metrics["RMS_e"]
    noisy = run(
        load_scenario(BASE, [*sets, "sensors={seed: 1, position_noise: 0.3, heading_noise: 0.0087, latency: 0.09}"])
    )
    assert noisy.ok and noisy.metrics["RMS_e"] > ideal
    again = run(
        load_scenario(BASE, [*sets, "sensors={seed: 1, position_noise: 0.3, heading_noise: 0.0087, latency: 0.09}"])
    )
    assert again.metrics == noisy.metrics  # same seed, same run


@pytest.mark.parametrize(
    "sets, field",
    [
        (["sensors={position_noise: -0.1}"], "sensors.position_noise"),
        (["sensors={heading_noise: 10.0}"], "sensors.heading_noise"),
        (["sensors={seed: -1}"], "sensors.seed"),
        (["sensors={seed: 1.5}"], "sensors.seed"),
        (["sensors={dropout: 1.0}"], "sensors.dropout"),
        (["sensors={position_drift_tau: 0.0}"], "sensors.position_drift_tau"),
        (["sensors={gps_noise: 0.3}"], "gps_noise"),
        (["dt=0.01", "sensors={latency: 0.015}"], "sensors.latency"),
        (["dt=0.01", "control_period=0.015"], "control_period"),
        (["dt=0.01", "control_period=0.05", "duration=10.02"], "duration"),
        (["coupling=continuous", "sensors={position_noise: 0.1}"], "sensors"),
        (["coupling=continuous", "dt=0.01", "control_period=0.05"], "control_period"),
        (["actuators={deadband_tau_u: -1.0}"], "actuators.deadband_tau_u"),
    ],
)
def test_bad_imperfections_are_refused_naming_the_field(sets: list[str], field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        load_scenario(BASE, sets)


@pytest.mark.parametrize(
    "sets, field",
    [
        (["sensors={velocity_noise: -0.05}"], "sensors.velocity_noise"),
        (["dt=0.01", "sensors={latency: 0.015}"], "sensors.latency"),
        (["dt=0.01", "control_period=0.015"], "control_period"),
    ],
)
def test_iqv_offline_exits_2_naming_the_field(sets: list[str], field: str, capsys) -> None:
    assert offline_cli.main([str(BASE), *[a for s in sets for a in ("--set", s)]]) == 2
    assert field in capsys.readouterr().err


CAMPAIGN = """
name: noisy
base: kambara_cycloid_var.yaml
set: {duration: 6.0, sensors: {latency: 0.06, heading_noise: 0.0087}}
seed: 5
runs: 2
grid:
  sensors.seed: [1, 2]
random:
  sensors.position_noise: {dist: uniform, low: 0.05, high: 0.5}
  sensors.velocity_noise: {dist: uniform, low: 0.0, high: 0.1}
"""


def test_campaigns_vary_the_sensor_model_as_factors(tmp_path: Path) -> None:
    """A grid of noise seeds and random noise levels: every run's scenario carries its draw, the rows are the
    engine's runs of those scenarios, and the seed changes the result."""
    path = tmp_path / "noisy.yaml"
    path.write_text(CAMPAIGN)
    campaign = load_campaign(path)
    out = tmp_path / "out"
    run_campaign(campaign, out, workers=0)
    rows = load_results(out).to_pylist()
    assert len(rows) == 4
    for i, row in enumerate(rows):
        sc, columns = campaign.scenario(i)
        assert sc.sensors is not None and sc.sensors.latency_steps == 2 and sc.sensors.heading_noise == 0.0087
        assert sc.sensors.seed == (1, 1, 2, 2)[i]
        assert sc.sensors.position_noise == columns["sensors.position_noise"] == row["sensors.position_noise"]
        assert 0.05 <= sc.sensors.position_noise <= 0.5
        assert row["RMS_e"] == run(sc).metrics["RMS_e"]  # exactly (kernel or engine, either equals the engine)
    assert len({row["RMS_e"] for row in rows}) == 4


def test_each_thrusters_dead_zone_drops_its_small_commands() -> None:
    cat = ROOT / "config" / "scenarios" / "catamaran_circle.yaml"
    base = ["duration=10", "plant_thrusters={yaw_weight: 2.0}"]
    sc = load_scenario(cat, [*base, "actuators={thruster_deadband: 40.0}"])
    plant = make_thruster_plant(sc, Plant(sc.vessel))
    assert plant is not None
    free = plant.allocator.allocate(3.0, 0.5, 0.0)  # small forces on both propellers
    alloc = plant.command(3.0, 0.5)
    assert all(abs(c) < 40.0 for c in free.forces) and alloc.forces == (0.0,) * len(free.forces)
    assert alloc.achieved == plant.wrench(alloc.forces) == (0.0, 0.0, 0.0)
    big = plant.command(150.0, 2.0)
    assert big.forces == plant.allocator.allocate(150.0, 2.0, 0.0).forces  # above the dead zone: unchanged
    with_zone, without = run(sc), run(load_scenario(cat, base))
    names = [f"thrust_{t.name}_cmd" for t in sc.vessel.thrusters]
    logged = np.concatenate([with_zone.series[n] for n in names])
    assert not np.any((np.abs(logged) > 0.0) & (np.abs(logged) < 40.0))  # what the thrusters were given
    assert np.any(np.abs(np.concatenate([without.series[n] for n in names])) < 40.0)
    assert with_zone.metrics["RMS_e"] != without.metrics["RMS_e"]
    with pytest.raises(ValueError, match=r"actuators\.thruster_deadband: needs plant_thrusters"):
        load_scenario(cat, ["actuators={thruster_deadband: 40.0}"])
