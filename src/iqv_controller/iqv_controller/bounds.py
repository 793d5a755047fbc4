"""The documented bounds of the gains (docs/tuning.md), checked once (pure).

With the loop delay tau_loop = T + tau + dt/2 (T the slowest thruster's lag of
the vessel file, tau the measurement latency, dt the controller's period) and
the nominal model (1 - W) x the vessel file:

- speed loop (IQV): omega_u = (N1_hat / m11) (k_x + lambda_1) = (1 - W)(k_x + lambda_1);
  omega_u dt <= 0.3 (sampling) and omega_u tau_loop <= 1 (well damped);
  CL: the same with k_vx, k_vy (the velocity loops' bandwidth);
- adaptive loops (IQV, constant Gamma): the natural period T_n = 2 pi sqrt(N_hat beta)
  >= 40 tau_loop on both axes (N1_hat, N3_hat), and the damping
  (Gamma gamma / 2) sqrt(beta / N_hat) between 0.5 and 1;
- robust gains (IQV, constant Gamma): Gamma_1 <= tau_u_max, Gamma_2 <= tau_r_max
  (the -Gamma tanh(gamma S) term alone must not exceed what the actuators give).

``gain_bound_warnings`` returns one sentence per broken bound (empty: none);
iqv-tune's report lists them for the tuned and the baseline gains, and the
scenario loader and the controller node warn with them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from iqv_vessel_sim.model import VesselParams

SAMPLING_BOUND = 0.3  # omega dt
DELAY_BOUND = 1.0  # omega tau_loop
PERIOD_BOUND = 40.0  # T_n / tau_loop
DAMPING_RANGE = (0.5, 1.0)


def loop_delay(vessel: VesselParams, dt: float, latency: float = 0.0) -> float:
    """tau_loop = T + tau + dt/2 (s): the slowest thruster lag, the latency and half the period."""
    lag = max((t.time_constant for t in vessel.thrusters), default=0.0)
    return lag + latency + 0.5 * dt


def gain_bound_warnings(
    vessel: VesselParams, controller_type: str, W: float, gains: Mapping[str, Any], dt: float, latency: float = 0.0
) -> list[str]:
    """Each documented bound (module doc) these gains break, as a sentence naming the gain and the bound.

    ``gains``: the controller's full gain set (every gain of its type, e.g. ``dataclasses.asdict`` of
    the controller's gains); ``W`` the model uncertainty; ``dt`` the controller's period (s)."""
    g = gains
    tau = loop_delay(vessel, dt, latency)
    out: list[str] = []
    ref = "docs/tuning.md"

    def speed(label: str, omega: float) -> None:
        if omega * dt > SAMPLING_BOUND:
            out.append(
                f"{label}: the speed loop's bandwidth {omega:.3g} 1/s times dt = {dt:g} s is {omega * dt:.3g} "
                f"> {SAMPLING_BOUND:g} (sampling; unstable at 2; {ref})"
            )
        if omega * tau > DELAY_BOUND:
            out.append(
                f"{label}: the speed loop's bandwidth {omega:.3g} 1/s times the loop delay {tau:.3g} s is "
                f"{omega * tau:.3g} > {DELAY_BOUND:g} (it rings; limit cycles beyond ~3; {ref})"
            )

    if controller_type == "cl":
        speed("k_vx", g["k_vx"])
        speed("k_vy", g["k_vy"])
        return out
    scale = 1.0 - W
    speed("k_x + lambda_1", scale * (g["k_x"] + g["lambda_1"]))
    if g.get("gamma_mode", "constant") != "constant":
        return out
    lim = vessel.limits
    for axis, N, beta, Gamma, limit, unit in (
        ("surge", scale * vessel.N1, g["beta_1"], g["Gamma_1"], lim.tau_u_max, "N"),
        ("yaw", scale * vessel.N3, g["beta_2"], g["Gamma_2"], lim.tau_r_max, "N m"),
    ):
        i = 1 if axis == "surge" else 2
        period = 2.0 * math.pi * math.sqrt(N * beta)
        if period < PERIOD_BOUND * tau:
            out.append(
                f"beta_{i}: the {axis} adaptive loop's period 2 pi sqrt(N beta) = {period:.3g} s is below "
                f"{PERIOD_BOUND:g} x the loop delay = {PERIOD_BOUND * tau:.3g} s ({ref})"
            )
        damping = 0.5 * Gamma * g["gamma"] * math.sqrt(beta / N)
        if not DAMPING_RANGE[0] <= damping <= DAMPING_RANGE[1]:
            out.append(
                f"Gamma_{i}, gamma, beta_{i}: the {axis} adaptive loop's damping (Gamma gamma / 2) sqrt(beta / N) = "
                f"{damping:.3g}, outside [{DAMPING_RANGE[0]:g}, {DAMPING_RANGE[1]:g}] ({ref})"
            )
        if Gamma > limit:
            out.append(
                f"Gamma_{i} = {Gamma:g} {unit} is above the vessel's limit {limit:g} {unit}: the robust term alone "
                f"saturates the {axis} command ({ref})"
            )
    return out
