"""An independent, deliberately plain implementation of a scenario run, for tests.

Written from the paper's equations in matrix form with numpy (M, C, D as
3x3 matrices, np.linalg.solve, Y^T projections), sharing no code with the
project's numerics beyond reading the same YAML files. Slow, but short
scenarios are enough to check that the engine honours every field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _vessel(cfg: dict[str, Any]) -> dict[str, float]:
    v = cfg["vessel"]
    v = {"file": v} if isinstance(v, str) else v
    data = yaml.safe_load((CONFIG / "vessels" / v["file"]).read_text())
    p = {k: float(val) for k, val in data.items() if k not in ("name", "limits")}
    p.update({k: float(val) for k, val in data["limits"].items()})
    for k, val in (v.get("overrides") or {}).items():
        p[k] = float(val)
    if v.get("damping_model", "full") == "linear":
        for k in list(p):
            if "abs" in k:
                p[k] = 0.0
    return p


def _M(p):
    return np.array([[p["m11"], 0, 0], [0, p["m22"], p["m23"]], [0, p["m23"], p["m33"]]])


def _C(p, nu):
    u, v, r = nu
    c13 = -p["m22"] * v - p["m23"] * r
    c23 = p["m11"] * u
    return np.array([[0, 0, c13], [0, 0, c23], [-c13, -c23, 0]])


def _D(p, nu):
    u, v, r = np.abs(nu)
    return np.array(
        [
            [p["X_u"] + p["X_abs_u_u"] * u, 0, 0],
            [0, p["Y_v"] + p["Y_abs_v_v"] * v + p["Y_abs_r_v"] * r, p["Y_r"] + p["Y_abs_v_r"] * v + p["Y_abs_r_r"] * r],
            [0, p["N_v"] + p["N_abs_v_v"] * v + p["N_abs_r_v"] * r, p["N_r"] + p["N_abs_v_r"] * v + p["N_abs_r_r"] * r],
        ]
    )


def _path(tr: dict[str, Any], t: float) -> np.ndarray:
    """Rows: position, velocity, acceleration, jerk (2-vectors)."""
    kind = tr["type"]
    if kind == "linear":
        s = np.array(tr.get("start", [0, 0]), float)
        v = np.array(tr.get("velocity", [0.4, 0.2]), float)
        return np.array([s + v * t, v, [0, 0], [0, 0]])
    if kind == "cycloid":
        a, R, w = tr.get("speed", 0.6), tr.get("radius", 3.0), tr.get("omega", 0.02)
        c0 = np.array(tr.get("center", [0, 10]), float)
        # p = c0 + [a t - R cos wt, -R sin wt]; differentiate by hand
        wt = w * t
        return np.array(
            [
                c0 + [a * t - R * math.cos(wt), -R * math.sin(wt)],
                [a + R * w * math.sin(wt), -R * w * math.cos(wt)],
                [R * w**2 * math.cos(wt), R * w**2 * math.sin(wt)],
                [-R * w**3 * math.sin(wt), R * w**3 * math.cos(wt)],
            ]
        )
    raise NotImplementedError(kind)


def _disturbance(d: dict[str, Any] | None, t: float) -> np.ndarray:
    if not d or d["type"] == "none":
        return np.zeros(3)
    out = []
    for axis in ("f_u", "f_v", "f_r"):
        if d["type"] == "constant":
            out.append(float(d.get(axis, 0.0)))
            continue
        spec = d.get(axis, {})
        val = spec.get("bias", 0.0)
        for term in spec.get("terms", []):
            fn = math.sin if term.get("function", "sin") == "sin" else math.cos
            val += term["amplitude"] * fn(term["omega"] * t + term.get("phase", 0.0))
        out.append(val)
    return np.array(out)


def _wrap(a: float) -> float:
    """To (-pi, pi]."""
    w = (a + math.pi) % (2 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


def run_oracle(cfg: dict[str, Any]) -> dict[str, float]:
    p = _vessel(cfg)
    c = cfg["controller"]
    W = float(c.get("W", 0.2))
    ph = {k: (val * (1 - W) if not k.endswith("_max") else val) for k, val in p.items()}
    g = c["gains"]
    if isinstance(g, str):  # a gains file of config/gains
        g = yaml.safe_load((CONFIG / "gains" / g).read_text())
    kx, kpsi, l1, l2 = g["k_x"], g["k_psi"], g["lambda_1"], g["lambda_2"]
    G1, G2, b1, b2 = g["Gamma_1"], g["Gamma_2"], g["beta_1"], g["beta_2"]
    gam = g.get("gamma", 10.0)
    dt, T = float(cfg["dt"]), float(cfg["duration"])
    n = int(round(T / dt))
    coupling = cfg.get("coupling", "sampled")
    degrees = c.get("error_rotation", "heading") == "heading_degrees"

    Mh = _M(ph)
    Yh = np.array([[1, 0, 0], [0, 1, -ph["m23"] / ph["m22"]], [0, 0, 1]])
    Nh = Yh.T @ Mh @ Yh  # diagonal by construction
    Mt = _M(p)

    def kin(t, s):
        path = _path(cfg["trajectory"], t)
        (xd, yd), (x1, y1), (x2, y2), (x3, y3) = path
        ud = math.hypot(x1, y1)
        psid = math.atan2(y1, x1)
        rd = (x1 * y2 - y1 * x2) / ud**2
        # r_d' by the quotient rule
        rdd = ((x1 * y3 - y1 * x3) * ud**2 - (x1 * y2 - y1 * x2) * 2 * (x1 * x2 + y1 * y2)) / ud**4
        udd = (x1 * x2 + y1 * y2) / ud
        x, y, psi, u, v, r = s
        eE = np.array([x - xd, y - yd])
        pe = _wrap(psi - psid)
        if degrees:
            # (17)-(18) rotated by theta = wrap(psi) deg-as-rad; e_b' = (R^T)' e_E + R^T e_E'
            th, thd = _wrap(psi) * math.pi / 180, r * math.pi / 180
            Rt = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
            dRt = thd * np.array([[-math.sin(th), math.cos(th)], [-math.cos(th), -math.sin(th)]])
            eEd = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]]) @ [u, v] - [x1, y1]
            xe, ye = Rt @ eE
            xed, yed = dRt @ eE + Rt @ eEd
        else:
            Rt = np.array([[math.cos(psi), math.sin(psi)], [-math.sin(psi), math.cos(psi)]])
            xe, ye = Rt @ eE
            xed = u - ud * math.cos(pe) + r * ye
            yed = v + ud * math.sin(pe) - r * xe
        vdu = ud * math.cos(pe) - kx * xe
        vdr = rd - ud * ye - kpsi * math.sin(pe)
        ped = r - rd
        vdu_dot = udd * math.cos(pe) - ud * math.sin(pe) * ped - kx * xed
        vdr_dot = rdd - udd * ye - ud * yed - kpsi * math.cos(pe) * ped
        return dict(
            xE=eE[0],
            yE=eE[1],
            pe=pe,
            xe=xe,
            ye=ye,
            z1d=vdu,
            z3d=vdr,
            z1dd=vdu_dot,
            z3dd=vdr_dot,
            z1e=u - vdu,
            z3e=r - vdr,
        )

    def tau(s, k, cs):
        nu = np.array(s[3:6])
        # F_hat = -Y^T (C + D) nu with nominal parameters, rows 1 and 3
        F = -(Yh.T @ ((_C(ph, nu) + _D(ph, nu)) @ nu))
        S1 = k["z1e"] + l1 * cs[0]
        S2 = k["z3e"] + l2 * cs[1]
        tu = -F[0] + Nh[0, 0] * (k["z1dd"] - l1 * k["z1e"]) - cs[2] - G1 * math.tanh(gam * S1)
        tr = -F[2] + Nh[2, 2] * (k["z3dd"] - l2 * k["z3e"]) - cs[3] - G2 * math.tanh(gam * S2)
        return tu, tr, S1, S2

    def plant_rhs(t, s, tu, tr):
        psi = s[2]
        nu = np.array(s[3:6])
        R = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
        f = np.array([tu, 0.0, tr]) + _disturbance(cfg.get("disturbance"), t)
        nud = np.linalg.solve(Mt, f - (_C(p, nu) + _D(p, nu)) @ nu)
        return np.concatenate([R @ nu, nud])

    def rk3(f, t, y, h):
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + 3 * h / 4, y + 3 * h / 4 * k2)
        return y + h * (2 * k1 + 3 * k2 + 4 * k3) / 9

    s = np.array(list(cfg["start_pose"]) + list(cfg.get("start_velocity", [0, 0, 0])), float)
    k0 = kin(0.0, s)
    cs = np.array([-k0["z1e"] / l1, -k0["z3e"] / l2, 0.0, 0.0])
    log = []
    if coupling == "sampled":
        for i in range(n + 1):
            t = i * dt
            k = kin(t, s)
            S1 = k["z1e"] + l1 * cs[0]
            S2 = k["z3e"] + l2 * cs[1]
            cs = cs + dt * np.array([k["z1e"], k["z3e"], S1 / b1, S2 / b2])
            tu, tr, _, _ = tau(s, k, cs)
            log.append((t, *s, k["xE"], k["yE"], k["pe"], k["xe"], k["ye"], k["z1d"], k["z3d"], tu, tr))
            if i < n:
                s = rk3(lambda tt, ss, tu=tu, tr=tr: plant_rhs(tt, ss, tu, tr), t, s, dt)
    else:
        y = np.concatenate([s, cs])

        def full(t, y):
            k = kin(t, y[:6])
            tu, tr, S1, S2 = tau(y[:6], k, y[6:])
            return np.concatenate([plant_rhs(t, y[:6], tu, tr), [k["z1e"], k["z3e"], S1 / b1, S2 / b2]])

        for i in range(n + 1):
            t = i * dt
            k = kin(t, y[:6])
            tu, tr, _, _ = tau(y[:6], k, y[6:])
            log.append((t, *y[:6], k["xE"], k["yE"], k["pe"], k["xe"], k["ye"], k["z1d"], k["z3d"], tu, tr))
            if i < n:
                y = rk3(full, t, y, dt)
    a = np.array(log)
    times = a[:, 0]
    span = times[-1] - times[0]

    def mean(x):
        return float(np.sum((x[1:] + x[:-1]) * np.diff(times)) / 2 / span)

    u, r = a[:, 4], a[:, 6]
    ke = np.array([0.5 * nu @ Mt @ nu for nu in a[:, 4:7]])
    return {
        "MIA_xE": mean(np.abs(a[:, 7])),
        "MIA_yE": mean(np.abs(a[:, 8])),
        "MIA_psie": mean(np.abs(a[:, 9])),
        "MIA_xe": mean(np.abs(a[:, 10])),
        "MIA_ye": mean(np.abs(a[:, 11])),
        "MIA_ue": mean(np.abs(u - a[:, 12])),
        "MIA_re": mean(np.abs(r - a[:, 13])),
        "MIAC_tu": mean(np.abs(a[:, 14])),
        "MIAC_tr": mean(np.abs(a[:, 15])),
        "RMS_e": math.sqrt(mean(a[:, 7] ** 2 + a[:, 8] ** 2)),
        "Km": mean(ke),
    }
