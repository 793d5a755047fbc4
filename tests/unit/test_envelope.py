"""The thrust envelope (iqv_vessel_sim.envelope) and the controller's saturation onto it.

References: the closed-form parallelogram of a symmetric twin layout, and linear programmes
(scipy.optimize.linprog) over the thruster box for the support function and for membership;
the box's per-axis clamp (model.clamp_wrench) for the packed box; the offline engine for the
batch kernel; the catamaran example tracking with the envelope against the box the vessel file's
recipe gives (docs/real-vessel.md).
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from iqv_controller.factory import controller_from_config
from iqv_controller.iqv import saturate
from iqv_metrics.offline import batch
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import Scenario, load_scenario
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.envelope import (
    ENVELOPE_FLOATS,
    ThrustEnvelope,
    box_envelope,
    saturate_onto,
    thrust_envelope,
)
from iqv_vessel_sim.model import Thruster, clamp_wrench, load_vessel
from iqv_vessel_sim.thrusters import configuration_matrix


def twin(forward: float, reverse: float, l: float = 0.395) -> tuple[Thruster, ...]:
    return (
        Thruster("port", -0.9, -l, 0.0, forward, reverse),
        Thruster("starboard", -0.9, l, 0.0, forward, reverse),
    )


def with_tunnel() -> tuple[Thruster, ...]:
    """Twin stern propellers and a bow tunnel thruster: sway is allocated (held at zero)."""
    return twin(119.7, 66.7) + (Thruster("bow", 0.8, 0.0, math.pi / 2, 40.0, 40.0),)


def lp_support(thrusters: tuple[Thruster, ...], d: tuple[float, float], sway_zero: bool) -> float:
    """max d . (X, N) over the thruster box (and B_Y f = 0), by linprog."""
    B = configuration_matrix(thrusters)
    bounds = [(-t.max_reverse, t.max_forward) for t in thrusters]
    c = -(d[0] * B[0] + d[1] * B[2])
    eq = {"A_eq": B[[1]], "b_eq": [0.0]} if sway_zero else {}
    res = linprog(c, bounds=bounds, method="highs", **eq)
    assert res.status == 0
    return float(-res.fun)


def lp_feasible(thrusters: tuple[Thruster, ...], X: float, N: float, sway_zero: bool) -> bool:
    """Some forces in the box give (X, N) (and Y = 0), by linprog, within 1e-7 of the demand."""
    B = configuration_matrix(thrusters)
    rows = [0, 1, 2] if sway_zero else [0, 2]
    target = {0: X, 1: 0.0, 2: N}
    n = len(thrusters)
    # min s subject to |B_j f - target_j| <= s: s = 0 exactly when the demand is achievable
    A, b = [], []
    for j in rows:
        A.append(list(B[j]) + [-1.0])
        b.append(target[j])
        A.append(list(-B[j]) + [-1.0])
        b.append(-target[j])
    bounds = [(-t.max_reverse, t.max_forward) for t in thrusters] + [(0.0, None)]
    res = linprog([0.0] * n + [1.0], A_ub=A, b_ub=b, bounds=bounds, method="highs")
    return res.status == 0 and res.fun <= 1e-7 * max(1.0, abs(X), abs(N))


def support(env: ThrustEnvelope, d: tuple[float, float]) -> float:
    return max(d[0] * v[0] + d[1] * v[1] for v in env.vertices)


def test_symmetric_twin_is_the_closed_form_parallelogram() -> None:
    F, R, l = 119.7, 66.7, 0.395
    env = thrust_envelope(twin(F, R, l))
    expected = {(2 * F, 0.0), (-2 * R, 0.0), (F - R, l * (F + R)), (F - R, -l * (F + R))}
    assert len(env.vertices) == 4 and not env.sway
    for v in env.vertices:
        assert min(math.dist(v, e) for e in expected) < 1e-9, v
    assert env.yaw_range == pytest.approx((-l * (F + R), l * (F + R)), rel=1e-12)
    assert env.surge_range == pytest.approx((-2 * R, 2 * F), rel=1e-12)
    # -R <= (X +- N/l)/2 <= F: the half-planes are these four, up to their scale
    for a, b, _ in env.half_planes:
        assert math.hypot(a, b) == pytest.approx(1.0)
    for X, N in ((0.0, 0.0), (200.0, 10.0), (-120.0, 5.0), (50.0, -70.0), (300.0, 0.0), (26.5, 73.6)):
        inside = all(-R - 1e-9 <= (X + s * N / l) / 2 <= F + 1e-9 for s in (1.0, -1.0))
        assert env.contains(X, N) == inside, (X, N)


@pytest.mark.parametrize("layout", ["twin_weak", "twin_asymmetric", "with_tunnel"])
def test_support_function_equals_the_linear_programme(layout: str) -> None:
    thrusters = {
        "twin_weak": twin(119.7, 66.7),
        "twin_asymmetric": (
            Thruster("port", -0.9, -0.4, 0.0, 150.0, 30.0),
            Thruster("starboard", -1.0, 0.35, 0.05, 100.0, 60.0),
        ),
        "with_tunnel": with_tunnel(),
    }[layout]
    env = thrust_envelope(thrusters)
    assert env.sway == (layout == "with_tunnel")
    for k in range(72):
        d = (math.cos(k * math.pi / 36 + 0.01), math.sin(k * math.pi / 36 + 0.01))
        assert support(env, d) == pytest.approx(lp_support(thrusters, d, env.sway), rel=1e-9, abs=1e-9)


def test_saturation_stays_inside_and_leaves_feasible_demands_alone() -> None:
    rng = random.Random(7)
    for thrusters in (twin(119.7, 66.7), with_tunnel()):
        env = thrust_envelope(thrusters)
        E = env.packed
        assert len(E) == ENVELOPE_FLOATS
        r_lo, r_hi = env.yaw_range
        for _ in range(100):
            X, N = rng.uniform(-600.0, 600.0), rng.uniform(-150.0, 150.0)
            su, sr, sat_u, sat_r = saturate_onto(X, N, E)
            assert lp_feasible(thrusters, su, sr, env.sway), (X, N, su, sr)
            feasible = lp_feasible(thrusters, X, N, env.sway)
            if feasible and env.contains(X, N, tol=-1e-9):  # strictly inside: untouched
                assert (su, sr, sat_u, sat_r) == (X, N, False, False)
            if not feasible:
                assert sat_u or sat_r
            # yaw first: tau_r only ever clamped to the yaw range
            assert sr == min(max(N, r_lo), r_hi) and sat_r == (sr != N)


def test_yaw_comes_first_then_surge_takes_the_chord() -> None:
    F, R, l = 119.7, 66.7, 0.395
    E = thrust_envelope(twin(F, R, l)).packed
    # 93 N ahead with 70 N m: the chord at 70 N m is X in [-2R + 70/l, 2F - 70/l]; 93 is inside it
    assert saturate_onto(93.0, 50.0, E) == (93.0, 50.0, False, False)
    su, sr, sat_u, sat_r = saturate_onto(93.0, 70.0, E)
    assert (sr, sat_r, sat_u) == (70.0, False, True) and su == pytest.approx(2 * F - 70.0 / l)
    # beyond the largest yaw moment: the vertex (F - R, l (F + R)), surge moved there too
    su, sr, sat_u, sat_r = saturate_onto(0.0, 500.0, E)
    assert sat_r and sat_u and (su, sr) == pytest.approx((F - R, l * (F + R)))


def test_the_packed_box_is_the_per_axis_clamp_bit_for_bit() -> None:
    rng = random.Random(3)
    E = box_envelope(160.0, 40.0)
    for _ in range(500):
        tu, tr = rng.uniform(-400, 400), rng.uniform(-100, 100)
        su, sr, sat_u, sat_r = saturate(tu, tr, True, E)
        assert (su, sr) == clamp_wrench(tu, tr, 160.0, 40.0)
        assert (sat_u, sat_r) == (su != tu, sr != tr)
    assert saturate(500.0, -90.0, False, E) == (500.0, -90.0, False, False)


def test_degenerate_layouts_are_refused() -> None:
    with pytest.raises(ValueError, match="no thruster layout"):
        thrust_envelope(())
    one = (Thruster("main", -1.0, 0.0, 0.0, 100.0, 50.0),)  # no yaw moment: no area
    with pytest.raises(ValueError, match="has no area"):
        thrust_envelope(one)


def test_largest_inscribed_box_is_the_vessel_files_recipe() -> None:
    env = thrust_envelope(load_vessel(resolve_config_file("catamaran_usv.yaml", "vessels")).thrusters)
    # |X|/2 + |N|/0.79 <= 133 N at X = 160 N (docs/real-vessel.md, section 8)
    assert env.largest_box(160.0) == pytest.approx((133.0 - 80.0) * 0.79, rel=1e-9)
    assert env.largest_box(300.0) == 0.0


def catamaran(sets: list[str], vessel_file: str = "catamaran_usv.yaml") -> Scenario:
    return load_scenario(
        "catamaran_circle.yaml",
        [f"vessel.file={vessel_file}", "plant_thrusters={yaw_weight: 2.0}", "plant_saturation=false", *sets],
    )


def rms_after(scenario: Scenario, after: float) -> float:
    r = run(scenario)
    assert r.diverged_at is None
    t, e2 = r.series["t"], r.series["x_E"] ** 2 + r.series["y_E"] ** 2
    keep = t >= after
    return float(np.sqrt(np.trapezoid(e2[keep], t[keep]) / (t[keep][-1] - t[keep][0])))


def test_the_catamaran_tracks_better_on_the_envelope_than_on_the_largest_box(tmp_path: Path) -> None:
    """The example from 20 m off, through its propellers; and the same hull with the Otter's real propellers
    (119.7 N ahead, 66.7 N astern each, 0.1 s) and the recipe's box for them (110 N, 9.2 N m)."""
    start = "start_pose=[20.0, 5.0, 0.0]"
    box = rms_after(catamaran([start, "controller.saturation=box"]), 20.0)
    env = rms_after(catamaran([start, "controller.saturation=envelope"]), 20.0)
    assert env < 0.7 * box, (env, box)  # measured 0.255 m against 0.523 m
    weak = tmp_path / "catamaran_weak.yaml"
    shipped = resolve_config_file("catamaran_usv.yaml", "vessels").read_text()
    old = "max_forward: 239.0, max_reverse: 133.0, time_constant: 0.2"
    assert shipped.count(old) == 2
    weak.write_text(shipped.replace(old, "max_forward: 119.7, max_reverse: 66.7, time_constant: 0.1"))
    weak_box = ["vessel.overrides={tau_u_max: 110.0, tau_r_max: 9.2}"]
    box = rms_after(catamaran([*weak_box, "controller.saturation=box"], str(weak)), 20.0)
    env = rms_after(catamaran([*weak_box, "controller.saturation=envelope"], str(weak)), 20.0)
    assert env < 0.2 * box, (env, box)  # measured 0.023 m against 0.504 m


def test_a_vessel_without_thrusters_keeps_the_box() -> None:
    kambara = load_vessel(resolve_config_file("kambara.yaml", "vessels"))
    ctrl = controller_from_config(kambara, {"type": "iqv", "anti_windup": True, "saturation": "envelope"})
    assert ctrl.kernel_arguments()["E"] == box_envelope(kambara.limits.tau_u_max, kambara.limits.tau_r_max)
    with pytest.raises(ValueError, match="controller.saturation"):
        controller_from_config(kambara, {"type": "iqv", "saturation": "polygon"})


@pytest.mark.skipif(batch.disabled_reason() is not None, reason="batch kernel unavailable")
@pytest.mark.timeout(900)  # a cold compile of the kernel when its sources changed
@pytest.mark.parametrize("kind", ["iqv", "cl"])
def test_the_kernel_equals_the_engine_on_the_envelope(kind: str) -> None:
    sets = ["start_pose=[20.0, 5.0, 0.0]", "duration=40.0", "controller.saturation=envelope"]
    if kind == "cl":
        sets.append("controller={type: cl, W: 0.0, anti_windup: true, saturation: envelope}")
    sc = load_scenario("catamaran_circle.yaml", sets)
    assert batch.unsupported(sc) is None
    (row,) = batch.run_batch([sc])
    r = run(sc)
    assert r.diverged_at is None and row["diverged_at"] is None
    for key in ("RMS_e", "MIAC_tu", "MIAC_tr"):
        assert row[key] == pytest.approx(r.metrics[key], rel=1e-9), key
    # the envelope was used: the box run differs
    (row_box,) = batch.run_batch([load_scenario("catamaran_circle.yaml", [*sets, "controller.saturation=box"])])
    assert row_box["MIAC_tr"] != row["MIAC_tr"]
