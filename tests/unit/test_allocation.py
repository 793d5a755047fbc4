"""Thrust allocation against closed forms, and the vessel file's thruster layout.

Layouts (body FRD, N = x F_y - y F_x):
- twin-propeller catamaran: fixed stern thrusters at y = -b/2 (port) and
  +b/2 (starboard): X = f_p + f_s, N = b/2 (f_p - f_s), so
  f_p = X/2 + N/b, f_s = X/2 - N/b;
- the same plus a bow tunnel thruster at x_b pushing to starboard:
  f_bow = Y, f_p - f_s = (N - x_b Y) / (b/2), f_p + f_s = X.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.model import Thruster, load_vessel, vessel_from_dict
from iqv_vessel_sim.thrusters import ThrustAllocator, ThrusterLag, configuration_matrix

B = 0.9  # m, propeller spacing
FWD, REV = 239.0, 133.0  # N
X_BOW = 0.8  # m


def twin(time_constant: float = 0.0) -> list[Thruster]:
    return [
        Thruster("port", -0.9, -B / 2, 0.0, FWD, REV, time_constant),
        Thruster("starboard", -0.9, B / 2, 0.0, FWD, REV, time_constant),
    ]


def twin_bow() -> list[Thruster]:
    return twin() + [Thruster("bow", X_BOW, 0.0, math.pi / 2, 60.0, 60.0)]


@pytest.mark.parametrize("X, N", [(100.0, 20.0), (-150.0, 10.0), (0.0, -50.0), (300.0, 0.0), (250.0, -40.0)])
def test_twin_feasible_demands_match_the_closed_form(X, N):
    a = ThrustAllocator(twin()).allocate(X, N)
    assert a.exact
    assert a.forces == pytest.approx((X / 2 + N / B, X / 2 - N / B), abs=1e-9)
    assert a.achieved == pytest.approx((X, 0.0, N), abs=1e-9)


def test_twin_has_no_sway_and_its_envelope_is_asymmetric():
    alloc = ThrustAllocator(twin())
    assert alloc.dofs == ("surge", "yaw")
    env = alloc.envelope()
    assert env["surge_ahead"] == pytest.approx(2 * FWD)
    assert env["surge_astern"] == pytest.approx(2 * REV)
    assert env["yaw"] == pytest.approx(B / 2 * 2 * REV)  # f_p = -f_s, limited by the reverse side
    a = alloc.allocate(100.0, 10.0, Y=50.0)  # a sway demand the layout cannot give: not allocated
    assert a.achieved[1] == 0.0 and a.exact


@pytest.mark.parametrize("X, expected", [(600.0, (FWD, FWD)), (-400.0, (-REV, -REV))])
def test_twin_surge_beyond_the_limits_saturates_both(X, expected):
    a = ThrustAllocator(twin()).allocate(X, 0.0)
    assert not a.exact and a.saturated == (True, True)
    assert a.forces == pytest.approx(expected, abs=1e-6)
    assert a.achieved == pytest.approx((sum(expected), 0.0, 0.0), abs=1e-6)


@pytest.mark.parametrize("yaw_weight", [0.3, 1.0, 3.0])
def test_twin_infeasible_demand_is_the_weighted_least_squares_closed_form(yaw_weight):
    """X = 450 N, N = 50 N m needs f_p = 280 N > 239: with f_p at its limit the remaining 1-D problem
    min (X - f_p - f_s)^2 + (w (N - a (f_p - f_s)))^2, w = yaw_weight / a, a = B/2, has the closed form below."""
    X, N, a = 450.0, 50.0, B / 2
    w = yaw_weight / a
    f_p = FWD
    f_s = ((X - f_p) - w * w * a * (N - a * f_p)) / (1.0 + w * w * a * a)
    assert -REV < f_s < FWD
    out = ThrustAllocator(twin(), yaw_weight=yaw_weight).allocate(X, N)
    assert out.forces == pytest.approx((f_p, f_s), abs=1e-6)
    assert out.saturated == (True, False) and not out.exact


def test_the_priority_weight_trades_surge_for_yaw():
    X, N = 450.0, 50.0
    yaw_first = ThrustAllocator(twin(), yaw_weight=1e3).allocate(X, N)
    surge_first = ThrustAllocator(twin(), yaw_weight=1e-3).allocate(X, N)
    assert yaw_first.achieved[2] == pytest.approx(N, rel=1e-4)  # heading kept, surge given up
    assert yaw_first.achieved[0] == pytest.approx(2 * FWD - 2 * N / B, rel=1e-4)
    assert surge_first.achieved[0] == pytest.approx(X, rel=1e-4)  # surge kept, yaw given up
    assert surge_first.achieved[2] == pytest.approx(B / 2 * (FWD - (X - FWD)), rel=1e-4)


def test_bow_tunnel_thruster_layout_matches_the_closed_form():
    alloc = ThrustAllocator(twin_bow())
    assert alloc.dofs == ("surge", "sway", "yaw")
    for X, Y, N in [(100.0, 0.0, 20.0), (150.0, 30.0, -10.0), (-50.0, -40.0, 30.0)]:
        a = alloc.allocate(X, N, Y)
        diff = (N - X_BOW * Y) / (B / 2)
        assert a.exact
        assert a.forces == pytest.approx(((X + diff) / 2, (X - diff) / 2, Y), abs=1e-9)
        assert a.achieved == pytest.approx((X, Y, N), abs=1e-9)


def test_bow_thruster_helps_yaw_when_sway_is_cheap():
    """N = 160 N m at X = 0 exceeds the differential thrust's pure yaw (B/2 * 2 * 133 = 119.7 N m).
    With a small sway weight the tunnel thruster gives the rest, f_bow = (N - 119.7) / x_b, at the
    cost of that much sway; with the default weight surge and yaw give way instead."""
    X, N = 0.0, 160.0
    strict = ThrustAllocator(twin_bow()).allocate(X, N)
    cheap = ThrustAllocator(twin_bow(), sway_weight=1e-4).allocate(X, N)
    f_bow = (N - B / 2 * 2 * REV) / X_BOW
    assert cheap.achieved[0] == pytest.approx(X, abs=0.05) and cheap.achieved[2] == pytest.approx(N, rel=1e-3)
    assert cheap.forces[2] == pytest.approx(f_bow, rel=1e-3)
    assert abs(strict.achieved[1]) < 0.5 * f_bow
    assert abs(strict.achieved[0]) + abs(strict.achieved[2] - N) > 10.0


def test_bounds_hold_and_achieved_is_B_f_for_random_demands():
    rng = np.random.default_rng(3)
    alloc = ThrustAllocator(twin_bow(), yaw_weight=2.0)
    Bm = configuration_matrix(alloc.thrusters)
    for _ in range(200):
        X, Y, N = rng.uniform(-800, 800), rng.uniform(-100, 100), rng.uniform(-300, 300)
        a = alloc.allocate(X, N, Y)
        f = np.array(a.forces)
        assert np.all(f <= alloc.upper + 1e-9) and np.all(f >= alloc.lower - 1e-9)
        assert np.allclose(Bm @ f, a.achieved, atol=1e-9)


def test_non_finite_demand_and_degenerate_layouts_are_rejected():
    with pytest.raises(ValueError, match="non-finite"):
        ThrustAllocator(twin()).allocate(math.nan, 0.0)
    centre = [Thruster("a", -1.0, 0.0, 0.0, 100, 100), Thruster("b", -0.5, 0.0, 0.0, 100, 100)]
    with pytest.raises(ValueError, match="surge force and yaw moment independently"):
        ThrustAllocator(centre)
    with pytest.raises(ValueError, match="yaw_weight"):
        ThrustAllocator(twin(), yaw_weight=0.0)


def test_thruster_lag_is_the_exact_first_order_response():
    lag = ThrusterLag(twin(time_constant=0.4))
    for _ in range(10):
        f = lag.step([200.0, -100.0], 0.05)
    assert f == pytest.approx([200.0 * (1 - math.exp(-0.5 / 0.4)), -100.0 * (1 - math.exp(-0.5 / 0.4))])
    assert list(ThrusterLag(twin()).step([5.0, 6.0], 0.05)) == [5.0, 6.0]  # no lag: immediate


# ---------------------------------------------------------------- the vessel file's layout
def base_vessel() -> dict:
    return load_vessel(config_dir() / "vessels" / "kambara.yaml").to_dict()


def test_vessel_file_thrusters_round_trip_with_axis_and_angle():
    data = base_vessel()
    data["thrusters"] = [
        {
            "name": "port",
            "x": -0.9,
            "y": -0.45,
            "axis": "surge",
            "max_forward": 239,
            "max_reverse": 133,
            "time_constant": 0.3,
        },
        {"name": "bow", "x": 0.8, "y": 0.0, "angle": 1.2, "max_forward": 50, "max_reverse": 50},
    ]
    v = vessel_from_dict(data)
    assert v.thrusters[0].angle == 0.0 and v.thrusters[0].time_constant == 0.3
    assert v.thrusters[1].angle == 1.2 and v.thrusters[1].time_constant == 0.0
    assert vessel_from_dict(v.to_dict()) == v


@pytest.mark.parametrize(
    "change, message",
    [
        ({"max_reverse": -1.0}, r"thrusters\[0\]\.max_reverse: expected a number >= 0"),
        ({"axis": "heave"}, r"thrusters\[0\]\.axis: expected one of surge, sway"),
        ({"angle": 0.0}, r"thrusters\[0\]\.angle: give exactly one of angle"),
        ({"name": "1st"}, r"thrusters\[0\]\.name: expected a letter"),
        ({"time_constant": math.nan}, r"thrusters\[0\]\.time_constant: expected a finite number"),
        ({"max_forward": 0.0, "max_reverse": 0.0}, r"thrusters\[0\]\.max_forward: max_forward \+ max_reverse"),
        ({"thrust": 1.0}, r"thrusters\[0\]\.thrust: unknown key"),
    ],
)
def test_bad_thruster_fields_are_named(change, message):
    data = base_vessel()
    entry = {"name": "port", "x": -0.9, "y": -0.45, "axis": "surge", "max_forward": 239, "max_reverse": 133}
    entry.update(change)
    data["thrusters"] = [entry]
    with pytest.raises(ValueError, match=message):
        vessel_from_dict(data)


def test_missing_field_empty_list_and_duplicate_names_are_named():
    data = base_vessel()
    data["thrusters"] = [{"name": "port", "x": -0.9, "y": -0.45, "axis": "surge", "max_forward": 239}]
    with pytest.raises(ValueError, match=r"thrusters\[0\]\.max_reverse: required key is missing"):
        vessel_from_dict(data)
    data["thrusters"] = []
    with pytest.raises(ValueError, match=r"vessel\.thrusters: expected a non-empty list"):
        vessel_from_dict(data)
    t = {"name": "p", "x": -0.9, "y": -0.45, "axis": "surge", "max_forward": 239, "max_reverse": 133}
    data["thrusters"] = [t, dict(t)]
    with pytest.raises(ValueError, match=r"thrusters\[1\]\.name: duplicate"):
        vessel_from_dict(data)


#: magnitudes from the smallest normal number to the largest double (N and N m)
EXTREME_MAGNITUDES = [2.3e-308, 1e-300, 1e-6, 1.0, 1e3, 1e6, 1e9, 1e12, 1e50, 1e100, 1e200, 1e300, 1e307, 1e308]
EXTREME_MAGNITUDES.append(np.finfo(float).max)


def demand_directions(rng: np.random.Generator) -> list[tuple[float, ...]]:
    """(X, Y, N) unit directions: each axis alone both ways, every sign combination, random ones."""
    axes = [tuple(float(s) if i == j else 0.0 for i in range(3)) for j in range(3) for s in (1.0, -1.0)]
    corners = [(sx, sy, sn) for sx in (1.0, -1.0) for sy in (1.0, -1.0) for sn in (1.0, -1.0)]
    randoms = [tuple(float(v) for v in d / np.max(np.abs(d))) for d in rng.normal(size=(20, 3))]
    return axes + corners + randoms


@pytest.mark.parametrize("layout", ["twin", "twin_bow"])
@pytest.mark.parametrize("weights", [(1.0, 1.0), (3.0, 0.3), (1e6, 1e-6), (1e-6, 1e6)])
def test_every_finite_demand_gives_finite_forces_within_the_bounds(layout, weights):
    """Property over extreme magnitudes, every axis and sign, both solvers (closed form, bounded least
    squares): the forces are finite and within the limits, achieved is B f, and from 1e12 (a billion times
    any thruster's limit) the answer no longer depends on the magnitude and is saturated (for weights
    within 1e3 of each other: with weights 1e12 apart the regularisation, scaled to the larger one,
    outweighs the smaller one's error and keeps a thruster that only that axis wants near zero).
    Before: torque.z = 1e308 made `w * tau` overflow, scipy returned NaN and np.clip passed it on."""
    alloc = ThrustAllocator(twin() if layout == "twin" else twin_bow(), yaw_weight=weights[0], sway_weight=weights[1])
    Bm = configuration_matrix(alloc.thrusters)
    span = alloc.upper - alloc.lower
    solvers = set()
    for d in demand_directions(np.random.default_rng(11)):
        far = None
        for mag in EXTREME_MAGNITUDES:
            X, Y, N = (mag * c for c in d)
            a = alloc.allocate(X, N, Y)
            f = np.array(a.forces)
            where = f"{layout} {weights}: demand {mag:g} x {d} -> {a.forces}"
            assert np.all(np.isfinite(f)) and np.all(np.isfinite(a.achieved)), where
            assert np.all(f <= alloc.upper) and np.all(f >= alloc.lower), where
            assert np.allclose(Bm @ f, a.achieved, rtol=0.0, atol=1e-9), where
            solvers.add(a.exact)
            if mag >= 1e12:
                if far is None:
                    far = f
                    wanted = any(d[i] for i in alloc.rows)
                    assert any(a.saturated) or not wanted or max(weights) / min(weights) > 1e3, where
                assert np.all(np.abs(f - far) <= 1e-6 * span), f"{where}, at 1e12 x: {far}"
    assert solvers == {True, False}  # both the closed form and the bounded solver were exercised


@pytest.mark.parametrize(
    "demand, expected",
    [
        ((1e308, 0.0, 0.0), (FWD, FWD)),  # surge ahead: both propellers at their forward limit
        ((-1e308, 0.0, 0.0), (-REV, -REV)),
        ((0.0, 0.0, 1e308), (FWD, -REV)),  # yaw to starboard: f_p - f_s as large as the limits allow
        ((0.0, 0.0, -1e308), (-REV, FWD)),
        ((0.0, 1e308, 0.0), (0.0, 0.0)),  # sway: not allocated by a twin layout
    ],
)
def test_an_extreme_demand_on_one_axis_saturates_towards_it(demand, expected):
    """The linear term dominates an unbounded demand: min |W (c d - B f)|^2 tends to max d^T W^2 B f
    over the box, a vertex per axis (closed forms above)."""
    X, Y, N = demand
    a = ThrustAllocator(twin()).allocate(X, N, Y)
    assert a.forces == pytest.approx(expected, abs=1e-6)
