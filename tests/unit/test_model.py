"""Vessel model, quasi-velocities and integrators against closed forms and identities."""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from iqv_vessel_sim import model
from iqv_vessel_sim import quasi_velocity as qv
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.sim.disturbances import disturbance_from_config
from iqv_vessel_sim.sim.integrators import euler_step, rk3_step, rk4_step
from iqv_vessel_sim.sim.plant import Plant

VESSELS = Path(__file__).resolve().parents[2] / "config" / "vessels"


@pytest.fixture(params=["sirene", "kambara"])
def vessel(request) -> model.VesselParams:
    return model.load_vessel(VESSELS / f"{request.param}.yaml")


def random_nu(rng: random.Random) -> tuple[float, float, float]:
    return rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)


def test_table_1_values_loaded() -> None:
    s = model.load_vessel(VESSELS / "sirene.yaml")
    k = model.load_vessel(VESSELS / "kambara.yaml")
    assert (s.m11, s.m22, s.m23, s.m33, s.N_abs_r_r) == (2234.5, 2234.5, -700.0, 2000.0, 26036.0)
    assert (k.m11, k.m22, k.m23, k.m33, k.X_u) == (175.4, 140.8, -35.0, 16.07, 120.0)
    assert k.limits.tau_r_max == 8.0 and s.limits.v_max == 0.8


def test_mass_matrix_symmetric_positive_definite(vessel) -> None:
    M = model.mass_matrix(vessel)
    assert np.array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_coriolis_is_skew_symmetric_and_does_no_work(vessel) -> None:
    rng = random.Random(1)
    for _ in range(20):
        nu = np.array(random_nu(rng))
        C = model.coriolis_matrix(vessel, nu)
        assert np.allclose(C, -C.T)
        assert nu @ C @ nu == pytest.approx(0.0, abs=1e-9)


def test_damping_uses_absolute_velocities(vessel) -> None:
    d_pos = model.damping_coefficients(vessel, 1.0, 0.5, 0.2)
    d_neg = model.damping_coefficients(vessel, -1.0, -0.5, -0.2)
    assert d_pos == d_neg
    p = vessel
    assert d_pos[1] == pytest.approx(p.Y_v + p.Y_abs_v_v * 0.5 + p.Y_abs_r_v * 0.2)
    assert d_pos[4] == pytest.approx(p.N_r + p.N_abs_v_r * 0.5 + p.N_abs_r_r * 0.2)


def test_energy_identity_kinetic_power(vessel) -> None:
    """d/dt KE = nu^T (tau + f - D nu): C does no work (finite difference along a trajectory)."""
    plant = Plant(vessel)
    s = [0.0, 0.0, 0.3, 0.8, -0.2, 0.1]
    tau_u, tau_r = 50.0, 3.0
    h = 1e-5
    d = plant.derivative(0.0, s, tau_u, tau_r)
    s_plus = [a + h * b for a, b in zip(s, d, strict=True)]
    s_minus = [a - h * b for a, b in zip(s, d, strict=True)]
    dke = (model.kinetic_energy(vessel, *s_plus[3:]) - model.kinetic_energy(vessel, *s_minus[3:])) / (2 * h)
    nu = np.array(s[3:])
    power = nu @ (np.array([tau_u, 0.0, tau_r]) - model.damping_matrix(vessel, nu) @ nu)
    assert dke == pytest.approx(power, rel=1e-6)


def test_quasi_velocity_kinetic_energy_identity(vessel) -> None:
    """1/2 nu^T M nu = 1/2 zeta^T N zeta with exact parameters (the IQV decomposition)."""
    rng = random.Random(2)
    Y = qv.y_matrix(vessel.Y23)
    N = Y.T @ model.mass_matrix(vessel) @ Y
    assert np.allclose(N, np.diag(qv.n_diagonal(vessel)), rtol=1e-12, atol=1e-9)
    for _ in range(20):
        nu = random_nu(rng)
        zeta = qv.zeta_from_nu(*nu, vessel.Y23)
        ke_zeta = 0.5 * sum(n * z * z for n, z in zip(qv.n_diagonal(vessel), zeta, strict=True))
        assert ke_zeta == pytest.approx(model.kinetic_energy(vessel, *nu), rel=1e-12)
        assert qv.nu_from_zeta(*zeta, vessel.Y23) == pytest.approx(nu, rel=1e-14)
        *_, coupling = qv.kinetic_energy_split(vessel, *nu)
        assert abs(coupling) < 1e-9 * max(1.0, model.kinetic_energy(vessel, *nu))


def test_iqv_equations_agree_with_the_original_dynamics(vessel) -> None:
    """Eqs. (10)-(12) give the same accelerations as M nu_dot = tau + f - C nu - D nu."""
    rng = random.Random(3)
    for _ in range(50):
        u, v, r = random_nu(rng)
        tau_u, tau_r = rng.uniform(-100, 100), rng.uniform(-10, 10)
        fu, fv, fr = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5)
        nu = np.array([u, v, r])
        M = model.mass_matrix(vessel)
        C, D = model.coriolis_matrix(vessel, nu), model.damping_matrix(vessel, nu)
        rhs = np.array([tau_u + fu, fv, tau_r + fr]) - (C + D) @ nu
        nu_dot = np.linalg.solve(M, rhs)
        F1, F2, F3 = qv.quasi_forces(vessel, vessel.Y23, u, v, r)
        N1, N2, N3 = qv.n_diagonal(vessel)
        z1_dot = (F1 + tau_u + fu) / N1  # (10)
        z2_dot = (F2 + fv) / N2  # (11)
        z3_dot = (F3 + tau_r + vessel.Y23 * fv + fr) / N3  # (12), f_zeta3 = Y23 f_v + f_r
        expected = qv.zeta_from_nu(nu_dot[0], nu_dot[1], nu_dot[2], vessel.Y23)  # zeta_dot = Y^-1 nu_dot
        assert (z1_dot, z2_dot, z3_dot) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert model.body_acceleration(vessel, u, v, r, tau_u + fu, fv, tau_r + fr) == pytest.approx(
            tuple(nu_dot), rel=1e-9, abs=1e-12
        )


def test_integrator_orders_of_convergence() -> None:
    """Global error of y' = -y + sin(t) (exact solution known) scales as h^p."""

    def f(t, y):
        return [-y[0] + math.sin(t)]

    def exact(t):  # y(0) = 1
        return 1.5 * math.exp(-t) + 0.5 * (math.sin(t) - math.cos(t))

    for step, order in ((euler_step, 1), (rk3_step, 3), (rk4_step, 4)):
        errors = []
        for n in (80, 160, 320):
            h = 2.0 / n
            y = [1.0]
            for k in range(n):
                y = step(f, k * h, y, h)
            errors.append(abs(y[0] - exact(2.0)))
        rates = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
        assert all(abs(rt - order) < 0.2 for rt in rates), (step.__name__, rates)


def test_bogacki_shampine_coefficients_on_a_cubic() -> None:
    """A third-order method integrates y' = 3 t^2 exactly in one step."""
    y = rk3_step(lambda t, y: [3 * t * t], 0.0, [0.0], 0.7)
    assert y[0] == pytest.approx(0.7**3, rel=1e-14)


def test_plant_with_zero_current_equals_plain_kinetics(vessel) -> None:
    s = [1.0, -2.0, 0.4, 0.7, 0.1, -0.05]
    a = Plant(vessel).derivative(0.0, s, 10.0, 1.0)
    b = Plant(vessel, current=OceanCurrent(0.0, 0.0)).derivative(0.0, s, 10.0, 1.0)
    assert a == b


def test_current_drifts_a_vessel_at_rest_in_the_water(vessel) -> None:
    """A vessel moving with the water (nu_r = 0, no thrust) keeps drifting with the current."""
    V = OceanCurrent(0.3, -0.2)
    psi = 0.7
    vc_u, vc_v = V.in_body(psi)
    s = [0.0, 0.0, psi, vc_u, vc_v, 0.0]
    d = Plant(vessel, current=V).derivative(0.0, s, 0.0, 0.0)
    assert d[0] == pytest.approx(0.3) and d[1] == pytest.approx(-0.2)
    assert d[3:] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_paper_disturbances() -> None:
    const = disturbance_from_config({"type": "constant", "f_u": 12.0, "f_v": -1.5, "f_r": 2.0})
    assert const(17.0) == (12.0, -1.5, 2.0)
    var = disturbance_from_config(
        yaml.safe_load((Path(__file__).resolve().parents[2] / "config/scenarios/kambara_linear_var.yaml").read_text())[
            "disturbance"
        ]
    )
    t = 3.7
    assert var(t) == pytest.approx(
        (
            2 + 1.5 * math.sin(0.3 * t) + 0.5 * math.cos(0.2 * t),
            1 + 0.5 * math.sin(0.1 * t) + 0.3 * math.cos(0.3 * t),
            1 + math.sin(0.2 * t) + 0.2 * math.cos(0.4 * t),
        ),
        rel=1e-15,
    )


def _vessel_dict() -> dict:
    return yaml.safe_load((VESSELS / "kambara.yaml").read_text())


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d.update(m11=-1.0), r"m11: expected a number > 0"),
        (lambda d: d.update(m23=-100.0), r"m23: M must be positive definite"),
        (lambda d: d.update(Y_v=-3.0), r"Y_v: expected a number >= 0"),
        (lambda d: d["limits"].update(tau_u_max=0.0), r"limits\.tau_u_max: expected a number > 0"),
        (lambda d: d.update(Z_w=1.0), r"Z_w: unknown key"),
        (lambda d: d.pop("N_r"), r"N_r: required key is missing"),
        (lambda d: d.update(m22="heavy"), r"m22: expected a number"),
        (lambda d: d.update(X_u=float("nan")), r"X_u: expected a finite number"),
    ],
)
def test_bad_vessel_files_raise_value_errors(tmp_path, mutate, match) -> None:
    data = _vessel_dict()
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=match):
        model.load_vessel(path)


def test_missing_and_malformed_files(tmp_path) -> None:
    with pytest.raises(ValueError, match="file not found"):
        model.load_vessel(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("m11: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        model.load_vessel(bad)


def test_an_unchanged_vessel_file_is_parsed_once_and_an_edited_one_again(tmp_path, monkeypatch) -> None:
    path = tmp_path / "boat.yaml"
    path.write_text(yaml.safe_dump(_vessel_dict()))
    parses: list[str] = []
    real = model.parse_yaml_mapping

    def counting(text: str, where: str) -> dict:
        parses.append(where)
        return real(text, where)

    monkeypatch.setattr(model, "parse_yaml_mapping", counting)
    first = model.load_vessel(path)
    assert model.load_vessel(path) is first and len(parses) == 1
    assert model.load_vessel(path, {"m11": 2 * first.m11}).m11 == 2 * first.m11  # overrides still apply
    assert model.load_vessel(path).m11 == first.m11  # ... to a copy: the cached vessel is unchanged
    # an edit is seen at once, even one of the same size within the same mtime tick, as is a broken file
    text = path.read_text()
    edited = text.replace(f"m11: {first.m11!r}", f"m11: {first.m11 + 1.0!r}", 1)
    assert edited != text and len(edited) == len(text)
    path.write_text(edited)
    assert model.load_vessel(path).m11 == first.m11 + 1.0 and len(parses) == 2
    path.write_text("m11: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        model.load_vessel(path)
    with pytest.raises(ValueError, match="not valid YAML"):  # an error is never cached as a vessel
        model.load_vessel(path)


def test_compiled_disturbance_equals_axis_evaluation() -> None:
    d = disturbance_from_config(
        {
            "type": "sinusoids",
            "f_u": {"bias": 0.5, "terms": [{"amplitude": 1.5, "omega": 0.3, "phase": 0.25, "function": "cos"}]},
            "f_r": {"terms": [{"amplitude": -2.0, "omega": 1.1}, {"amplitude": 0.1, "omega": 0.0, "function": "cos"}]},
        }
    )
    for t in (0.0, 0.37, 12.5, 499.99):
        assert d(t) == (d.f_u(t), d.f_v(t), d.f_r(t))
    assert d(1.0)[1] == 0.0


def test_copy_plain_is_a_deep_copy_of_yaml_data() -> None:
    from iqv_vessel_sim.validation import copy_plain

    data: dict[str, Any] = {"a": [1, {"b": 2.5}], "c": (3, [4]), "d": None, "e": np.array([1.0])}
    out = copy_plain(data)
    assert out["a"] == data["a"] and out["c"] == data["c"] and out["d"] is None
    out["a"][1]["b"] = 0.0
    out["c"][1].append(5)
    out["e"][0] = 9.0  # not YAML-shaped: copied by copy.deepcopy
    assert data == {"a": [1, {"b": 2.5}], "c": (3, [4]), "d": None, "e": data["e"]} and data["e"][0] == 1.0
