"""docs/from-your-boat.md end to end, on a vessel the project does not ship.

The true boat is built here: Kambara's parameters each perturbed by up to +-20 %, two stern
propellers with a LAG s lag, its odometry noisy (0.3 m, 0.5 deg, 0.05 m/s, 0.01 rad/s) and
stamped 0.1 s late. The user knows its thrusters and limits but not its hydrodynamics: the
prior is Kambara's parameters with the boat's layout. Each step is the documented command:

    iqv-manoeuvre TRUE_BOAT --out run.mcap --lag ... --*-noise ... --latency ...   (the boat's run)
    iqv-identify run.mcap --out my_boat.yaml --prior prior.yaml --latency 0.1 --report DIR
    iqv-tune my_boat_tuning.yaml --trials N --workers 0

Checked: the dominant parameters (m11, m22, m33, X_u, Y_v, N_r) within 10 % of the truth, the
held-out open-loop track closer than the prior's; the gains tuned on the identified model, run
on the true plant (its thrusters' envelope and lag) with the identified model in the controller,
over held-out start poses, within 1.5 x the error of gains searched the same way directly on
the true plant. Every closed-loop run (the searches and the check) has the boat's sensors: the
recording's noise and latency (the scenario's ``sensors`` block). Measured: 0.175 m against
0.351 m after 20 s; eq. (70): 8.78 m (another boat, seed 2027: 0.270 m against 0.253 m).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from iqv_metrics.identification import cli as identify_cli
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_metrics.tuning import cli as tune_cli
from iqv_vessel_sim.model import PACKED_KEYS, load_vessel

ROOT = Path(__file__).resolve().parents[2]
KAMBARA = load_vessel(ROOT / "config" / "vessels" / "kambara.yaml")
DOMINANT = ("m11", "m22", "m33", "X_u", "Y_v", "N_r")
LAG = 0.05  # s, each propeller's first-order lag (Kambara's yaw time constant m33 / N_r is ~0.8 s)
THRUSTERS = [
    {"name": "port", "x": -0.6, "y": -0.3, "axis": "surge", "max_forward": 120.0, "max_reverse": 120.0,
     "time_constant": LAG},
    {"name": "starboard", "x": -0.6, "y": 0.3, "axis": "surge", "max_forward": 120.0, "max_reverse": 120.0,
     "time_constant": LAG},
]  # fmt: skip
NOISE = ["--position-noise", "0.3", "--heading-noise", "0.5", "--velocity-noise", "0.05", "--yaw-rate-noise", "0.01"]
TRIALS = 48
#: step 3, the sensors described: the recording's noise and latency, in every closed-loop run
SENSORS = {
    "seed": 5,
    "position_noise": 0.3,
    "heading_noise": 0.00873,
    "velocity_noise": 0.05,
    "yaw_rate_noise": 0.01,
    "latency": 0.1,
}
#: held-out conditions on the true plant: start offsets (x, y m, psi rad) never seen by either search
HELD_OUT = ((-3.6, 10.7, 0.25), (-2.3, 9.4, -0.3), (-3.0, 10.0, 0.0), (-2.5, 10.8, 0.15))


def vessel_file(path: Path, name: str, params: dict[str, float]) -> Path:
    data = {"name": name, **params, "limits": {"tau_u_max": 140.0, "tau_r_max": 8.0, "u_max": 1.0, "v_max": 0.2}}
    data["thrusters"] = THRUSTERS
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    load_vessel(path)  # a valid vessel file
    return path


def tuning_files(d: Path, vessel: Path) -> Path:
    """A campaign on ``vessel`` (cycloid, 60 s scored after 20 s, random start poses) and a tuning spec over it."""
    d.mkdir()
    scenario = yaml.safe_load((ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml").read_text())
    scenario.update(name="boat_cycloid", duration=60.0, dt=0.05, plant_thrusters=True, metrics={"after": 20.0})
    scenario["vessel"] = {"file": str(vessel)}
    scenario["start_pose"] = [-3.0, 10.0, 0.0]  # the cycloid's start: the thrusters' envelope bounds the transient
    scenario["sensors"] = SENSORS  # the boat's odometry, as described in step 3
    scenario["controller"]["gains"] = str(ROOT / "config" / "gains" / "kambara_iqv_eq70.yaml")
    (d / "scenario.yaml").write_text(yaml.safe_dump(scenario, sort_keys=False))
    campaign = {
        "name": "boat_conditions",
        "base": "scenario.yaml",
        "seed": 11,
        "runs": 6,
        "random": {
            "start_pose": {"box": {"x": [-0.8, 0.8], "y": [-0.8, 0.8], "psi": [-0.3, 0.3]}},
            # the plant +-10 % around the file: gains robust to what the identification may have missed
            "plant_scale": {"params": "all", "dist": "uniform", "low": -0.1, "high": 0.1},
        },
    }
    (d / "conditions.yaml").write_text(yaml.safe_dump(campaign, sort_keys=False))
    spec = yaml.safe_load((ROOT / "config" / "tuning" / "kambara_iqv.yaml").read_text())
    spec.update(name="boat_iqv", train="conditions.yaml")
    spec["heldout"] = {"campaign": "conditions.yaml", "seed": 99, "runs": 2}
    spec["search"] = {"sampler": "tpe", "seed": 1, "trials": TRIALS, "batch": 4}
    # the robust form: a gain set is as good as its worst runs (noise drives fragile gains into limit cycles)
    spec["objective"] = {**spec["objective"], "statistic": "percentile", "percentile": 90}
    (d / "tuning.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return d / "tuning.yaml"


def tuned_gains(tuning: Path, out: Path) -> dict[str, float]:
    assert tune_cli.main([str(tuning), "--trials", str(TRIALS), "--workers", "0", "--out", str(out)]) == 0
    params = yaml.safe_load((out / "gains.yaml").read_text())
    (node,) = params
    return {k: float(v) for k, v in params[node]["ros__parameters"]["gains"].items()}


def true_plant_error(model: Path, truth: Path, tuning_dir: Path, gains: dict[str, float]) -> float:
    """Mean RMS ||e|| after 20 s (m) of ``gains`` over HELD_OUT, the controller designed on ``model`` (its
    nominal model (1 - W) x that file, as deployed with it), the plant the true boat (its thrusters' lag)."""
    design, true = load_vessel(model), load_vessel(truth)
    scale = {k: getattr(true, k) / getattr(design, k) for k in PACKED_KEYS if getattr(design, k) != getattr(true, k)}
    rms = []
    for x, y, psi in HELD_OUT:
        sets = [f"vessel.file={model}", f"vessel.plant_scale={scale}", f"start_pose=[{x}, {y}, {psi}]"]
        sets += [f"controller.gains.{k}={v}" for k, v in gains.items()]
        result = run(load_scenario(tuning_dir / "scenario.yaml", sets))
        assert result.ok
        rms.append(result.metrics["RMS_e"])
    return float(np.mean(rms))


@pytest.mark.full
@pytest.mark.timeout(1800)
def test_from_your_boat_end_to_end(tmp_path, capsys):
    rng = np.random.default_rng(2026)
    truth = {k: getattr(KAMBARA, k) * float(rng.uniform(0.8, 1.2)) for k in PACKED_KEYS}
    true_file = vessel_file(tmp_path / "true_boat.yaml", "true_boat", truth)
    prior = vessel_file(tmp_path / "prior.yaml", "prior", {k: getattr(KAMBARA, k) for k in PACKED_KEYS})

    # 1. record manoeuvres (here: the simulated true boat, noisy, lagged, late)
    mcap = tmp_path / "run.mcap"
    argv = [str(true_file), "--out", str(mcap), "--lag", str(LAG), "--latency", "0.1", "--seed", "3", *NOISE]
    assert identify_cli.manoeuvre_main(argv) == 0
    # 2. identify (the prior's thrusters give the input lag, the sensor description the latency)
    boat = tmp_path / "my_boat.yaml"
    argv = [str(mcap), "--out", str(boat), "--prior", str(prior), "--latency", "0.1", "--report", str(tmp_path / "id")]
    assert identify_cli.main(argv) == 0, capsys.readouterr().err
    identified = load_vessel(boat)
    errors = {k: getattr(identified, k) / truth[k] - 1.0 for k in PACKED_KEYS}
    summary = json.loads((tmp_path / "id" / "summary.json").read_text())
    print("relative errors:", {k: f"{100 * e:+.1f} %" for k, e in errors.items()})
    print("held-out validation:", summary["validation"], "prior:", summary["prior_validation"])
    for k in DOMINANT:
        assert abs(errors[k]) < 0.10, (k, errors[k])
    assert summary["validation"][0]["position_rms_m"] < 0.5 * summary["prior_validation"][0]["position_rms_m"]

    # 3./4. tune on the identified model, and (the reference) directly on the true plant
    gains_id = tuned_gains(tuning_files(tmp_path / "on_identified", boat), tmp_path / "tune_id")
    gains_true = tuned_gains(tuning_files(tmp_path / "on_truth", true_file), tmp_path / "tune_true")
    # 5. check on held-out conditions, on the true plant
    e_id = true_plant_error(boat, true_file, tmp_path / "on_truth", gains_id)
    e_true = true_plant_error(true_file, true_file, tmp_path / "on_truth", gains_true)
    e_paper = true_plant_error(true_file, true_file, tmp_path / "on_truth", {})
    print(f"true-plant RMS after 20 s: tuned on identified {e_id:.4f} m, on truth {e_true:.4f} m, ", end="")
    print(f"eq. (70) {e_paper:.4f} m, ratio {e_id / e_true:.3f}")
    assert e_id <= 1.5 * e_true
    assert e_id < e_paper  # the tuning did something on the true plant
