"""Validation on the held-out part of a recording: the model run open loop against the recorded inputs.

From the held-out part's first measured pose and velocity (smoothed, ``fit.start_velocity``), the plant
(``iqv_vessel_sim.sim.plant.Plant``, rk4 at the recording's period, each recorded wrench
held over its step, through the same input lag as the fit) is integrated over the whole
held-out part with no correction from the measurements. The errors against the recorded
odometry: position (m; RMS, largest and at the end), heading (rad, RMS) and the velocities
(RMS). An open-loop track drifts: the error in metres grows with the length of the part,
so the figures are quoted with that length (docs/identification.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.identification.data import Record, acting_wrench
from iqv_metrics.identification.fit import start_velocity
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.sim.plant import Plant

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Validation:
    name: str
    duration: float  # s, length of the held-out part
    position_rms: float  # m
    position_max: float  # m
    position_final: float  # m
    heading_rms: float  # rad
    velocity_rms: tuple[float, float, float]  # u, v (m/s), r (rad/s)
    t: FloatArray
    eta_sim: FloatArray  # (N, 3)
    nu_sim: FloatArray  # (N, 3)
    measured: Record

    def as_dict(self) -> dict[str, float | str]:
        return {
            "record": self.name,
            "duration_s": self.duration,
            "position_rms_m": self.position_rms,
            "position_max_m": self.position_max,
            "position_final_m": self.position_final,
            "heading_rms_rad": self.heading_rms,
            "u_rms_m_s": self.velocity_rms[0],
            "v_rms_m_s": self.velocity_rms[1],
            "r_rms_rad_s": self.velocity_rms[2],
        }


def open_loop(vessel: VesselParams, rec: Record, input_lag: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """(eta, nu) simulated over ``rec`` from its first sample, driven by its recorded wrench."""
    tau = acting_wrench(rec, input_lag)
    plant = Plant(vessel)
    s = [*map(float, rec.eta[0]), *map(float, start_velocity(rec, 0))]
    out = np.empty((len(rec), 6))
    out[0] = s
    for k in range(len(rec) - 1):
        s = plant.step(float(rec.t[k]), s, float(tau[k, 0]), float(tau[k, 1]), rec.dt, "rk4")
        out[k + 1] = s
    return out[:, :3], out[:, 3:]


def validate(vessel: VesselParams, rec: Record, input_lag: float = 0.0) -> Validation:
    """The open-loop errors of ``vessel`` on the held-out record ``rec`` (module doc)."""
    eta, nu = open_loop(vessel, rec, input_lag)
    dpos = np.hypot(eta[:, 0] - rec.eta[:, 0], eta[:, 1] - rec.eta[:, 1])
    dpsi = np.angle(np.exp(1j * (eta[:, 2] - rec.eta[:, 2])))
    dnu = nu - rec.nu
    return Validation(
        name=rec.name,
        duration=float(rec.t[-1] - rec.t[0]),
        position_rms=float(np.sqrt(np.mean(dpos**2))),
        position_max=float(np.max(dpos)),
        position_final=float(dpos[-1]),
        heading_rms=float(np.sqrt(np.mean(dpsi**2))),
        velocity_rms=tuple(float(x) for x in np.sqrt(np.mean(dnu**2, axis=0))),  # type: ignore[arg-type]
        t=rec.t,
        eta_sim=eta,
        nu_sim=nu,
        measured=rec,
    )
