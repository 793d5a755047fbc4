"""The velocity relative to the water, nu_r = nu - R(psi)^T V, has one home (current.water_relative_velocity):
the controller's water-speed sensor and the metrics' K_m both read it, checked against the rotation matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iqv_controller.factory import sensed_velocity
from iqv_metrics.evaluation.metrics import water_relative
from iqv_vessel_sim.current import OceanCurrent, water_relative_velocity


def _by_matrix(psi: float, u: float, v: float, V_x: float, V_y: float) -> tuple[float, float]:
    """nu - R(psi)^T [V_x, V_y, 0] with R the NED rotation of eq. (1), written out as a matrix."""
    R = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    rel = np.array([u, v]) - R.T @ np.array([V_x, V_y])
    return float(rel[0]), float(rel[1])


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5, math.pi / 2])
def test_water_relative_velocity_is_nu_minus_the_current_in_the_body(psi: float) -> None:
    u, v, V_x, V_y = 1.3, -0.4, 0.2, -0.15
    got = water_relative_velocity(math.cos(psi), math.sin(psi), u, v, V_x, V_y)
    assert got == pytest.approx(_by_matrix(psi, u, v, V_x, V_y), abs=1e-15)
    # carried along its heading by a current of its own ground speed: at rest in the water
    c, s = math.cos(psi), math.sin(psi)
    assert water_relative_velocity(c, s, 0.5, 0.0, 0.5 * c, 0.5 * s) == pytest.approx((0.0, 0.0), abs=1e-15)


def test_the_sensor_and_the_metrics_read_the_same_relative_velocity() -> None:
    current = OceanCurrent(0.2, -0.15)
    psi = np.array([0.0, 0.7, -2.5])
    u, v = np.array([1.3, 0.9, -0.2]), np.array([-0.4, 0.1, 0.3])
    u_r, v_r = water_relative({"u": u, "v": v, "psi": psi}, current)
    for k in range(len(psi)):
        expected = _by_matrix(float(psi[k]), float(u[k]), float(v[k]), 0.2, -0.15)
        assert (u_r[k], v_r[k]) == pytest.approx(expected, abs=1e-15)
        sensed = sensed_velocity("water", current, float(psi[k]), float(u[k]), float(v[k]))
        assert sensed == (float(u_r[k]), float(v_r[k]))  # the same formula, bit for bit
        assert sensed_velocity("ground", current, float(psi[k]), float(u[k]), float(v[k])) == (u[k], v[k])
    # no current: the ground velocity itself
    a, b = water_relative({"u": u, "v": v}, OceanCurrent())
    assert np.array_equal(a, u) and np.array_equal(b, v)
