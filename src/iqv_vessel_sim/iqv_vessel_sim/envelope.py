"""The thrust envelope: the set of (tau_u, tau_r) a thruster layout can give, and saturation onto it (pure).

A 3-DOF controller commands a surge force tau_u (N) and a yaw moment tau_r
(N m). With the thruster layout of the vessel file (``iqv_vessel_sim.thrusters``:
configuration matrix B, each force f_i in [-max_reverse_i, max_forward_i]) the
achievable commands are

    A = { (X, N) : X = B_X f, N = B_N f, f in the box }              sway free
    A = { (X, N) : X = B_X f, N = B_N f, B_Y f = 0, f in the box }   sway allocated

(sway is allocated, and so held at zero, exactly when the allocator does so:
rank B = 3, e.g. with a bow tunnel thruster). A is a convex polygon: the image
of the box (a zonotope, at most 2n edges) or of its slice by B_Y f = 0. Its
vertices come from the box's vertices (sway free: the 2^n corners) or from the
slice's (n - 1 forces at a bound, the last one solved from B_Y f = 0); the
polygon is their convex hull, written as half-planes a tau_u + b tau_r <= c.
For a symmetric twin layout (stern propellers at y = -+l, thrust F ahead and
R astern each; N = l (f_port - f_starboard)) it is the parallelogram
-R <= (X +- N / l) / 2 <= F, with vertices (2F, 0), (-2R, 0) and
(F - R, +-l (F + R)).

Saturation (``saturate_onto``), yaw first, then surge:

    tau_r_s = clamp(tau_r, [r_lo, r_hi])                the polygon's extent in tau_r
    tau_u_s = clamp(tau_u, [u_lo(tau_r_s), u_hi(tau_r_s)])  the polygon's chord at tau_r_s

Yaw first because the IQV and CL laws steer through tau_r and express the
surge error along the heading: a lost heading spoils surge too, while a surge
command short of its demand only slows the approach (the allocator's
``yaw_weight`` > 1 makes the same choice for an infeasible wrench). The
anti-windup flag of each axis is "that axis was moved" (an active constraint
on it). On a box (r in [-tau_r_max, tau_r_max], u in [-tau_u_max, tau_u_max])
the rule is the per-axis clamp, bit for bit. Near the polygon's extreme yaw
moments the chord is short: the largest yaw moments of a twin layout come with
a surge force (one propeller ahead at full thrust, the other astern at full
thrust), and the command then carries that surge force, flagged as saturated.

The polygon travels as one fixed-size tuple of floats (``packed``) so the
batch kernel compiles the same ``saturate_onto`` (``@scalar``, numba's nopython
subset): (r_lo, r_hi, a_0, b_0, c_0, ..., a_{K-1}, b_{K-1}, c_{K-1}) with
K = ENVELOPE_EDGES; unused half-planes are (0, 0, 1).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from iqv_vessel_sim.model import Thruster
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.thrusters import configuration_matrix

#: Half-planes the packed envelope holds (a zonotope of 6 thrusters has 12 edges).
ENVELOPE_EDGES = 12
#: Floats of a packed envelope: r_lo, r_hi and (a, b, c) per half-plane.
ENVELOPE_FLOATS = 2 + 3 * ENVELOPE_EDGES
#: Thrusters the vertex enumeration takes (2^n corners).
MAX_THRUSTERS = 12
_UNUSED = (0.0, 0.0, 1.0)  # 0 tau_u + 0 tau_r <= 1: always true


@dataclass(frozen=True)
class ThrustEnvelope:
    """The achievable (tau_u, tau_r) polygon of a layout (module doc)."""

    vertices: tuple[tuple[float, float], ...]  # (N, N m), counter-clockwise in the (tau_u, tau_r) plane
    half_planes: tuple[tuple[float, float, float], ...]  # (a, b, c): a tau_u + b tau_r <= c, (a, b) unit
    sway: bool  # the layout allocates sway (held at zero here)

    @property
    def yaw_range(self) -> tuple[float, float]:
        """(smallest, largest) tau_r of the polygon (N m)."""
        r = [v[1] for v in self.vertices]
        return min(r), max(r)

    @property
    def surge_range(self) -> tuple[float, float]:
        """(smallest, largest) tau_u of the polygon (N)."""
        u = [v[0] for v in self.vertices]
        return min(u), max(u)

    @property
    def packed(self) -> tuple[float, ...]:
        """The fixed-size tuple ``saturate_onto`` takes (module doc)."""
        r_lo, r_hi = self.yaw_range
        return pack_envelope(r_lo, r_hi, self.half_planes)

    def contains(self, tau_u: float, tau_r: float, tol: float = 1e-9) -> bool:
        """Whether (tau_u, tau_r) lies in the polygon (``tol`` relative to its size)."""
        scale = max(max(abs(v[0]), abs(v[1])) for v in self.vertices)
        return all(a * tau_u + b * tau_r <= c + tol * scale for a, b, c in self.half_planes)

    def largest_box(self, tau_u_max: float) -> float:
        """The largest tau_r_max (N m) whose box [-tau_u_max, tau_u_max] x [-tau_r_max, tau_r_max] lies inside."""
        best = math.inf
        for a, b, c in self.half_planes:
            slack = c - abs(a) * tau_u_max  # the worst corner's a tau_u
            if slack < 0.0:
                return 0.0
            if b != 0.0:
                best = min(best, slack / abs(b))
        return best


def pack_envelope(r_lo: float, r_hi: float, half_planes: Sequence[tuple[float, float, float]]) -> tuple[float, ...]:
    """(r_lo, r_hi, a_0, b_0, c_0, ...), padded to ENVELOPE_EDGES with (0, 0, 1)."""
    if len(half_planes) > ENVELOPE_EDGES:
        raise ValueError(
            f"thrust envelope: {len(half_planes)} edges, the controller takes at most {ENVELOPE_EDGES} "
            "(use saturation: box)"
        )
    flat: list[float] = [float(r_lo), float(r_hi)]
    for h in tuple(half_planes) + (_UNUSED,) * (ENVELOPE_EDGES - len(half_planes)):
        flat.extend(float(v) for v in h)
    return tuple(flat)


def box_envelope(tau_u_max: float, tau_r_max: float) -> tuple[float, ...]:
    """The box |tau_u| <= tau_u_max (N), |tau_r| <= tau_r_max (N m), packed (saturation is the per-axis clamp)."""
    return pack_envelope(-tau_r_max, tau_r_max, ((1.0, 0.0, tau_u_max), (-1.0, 0.0, tau_u_max)))


def _hull(points: Sequence[tuple[float, float]], tol: float) -> list[tuple[float, float]]:
    """Convex hull, counter-clockwise, collinear points dropped (Andrew's monotone chain)."""
    pts = sorted(set(points))

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for seq, chain in ((pts, lower), (reversed(pts), upper)):
        for p in seq:
            while len(chain) >= 2 and cross(chain[-2], chain[-1], p) <= tol:
                chain.pop()
            chain.append(p)
    return lower[:-1] + upper[:-1]


def _vertices(B: np.ndarray, lo: np.ndarray, hi: np.ndarray, sway: bool) -> list[tuple[float, float]]:
    """Candidate (X, N) vertices of the polygon: images of the vertices of the box or of its slice."""
    n = B.shape[1]
    out: list[tuple[float, float]] = []
    if not sway:
        for corner in itertools.product((0, 1), repeat=n):
            f = np.where(np.array(corner) == 1, hi, lo)
            out.append((float(B[0] @ f), float(B[2] @ f)))
        return out
    by = B[1]
    span = float(np.max(np.abs(by)) * np.max(hi - lo))
    for j in range(n):
        others = [i for i in range(n) if i != j]
        for corner in itertools.product((0, 1), repeat=n - 1):
            f = np.zeros(n)
            for i, c in zip(others, corner, strict=True):
                f[i] = hi[i] if c else lo[i]
            rest = float(by[others] @ f[others])
            if abs(by[j]) > 1e-12 * max(span, 1e-300):
                f[j] = -rest / by[j]
                if not (lo[j] - 1e-12 * (hi[j] - lo[j]) <= f[j] <= hi[j] + 1e-12 * (hi[j] - lo[j])):
                    continue
            elif abs(rest) > 1e-12 * max(span, 1e-300):
                continue  # thruster j has no sway: the corner must already balance sway
            f[j] = min(max(f[j], lo[j]), hi[j])
            out.append((float(B[0] @ f), float(B[2] @ f)))
    return out


def thrust_envelope(thrusters: Sequence[Thruster]) -> ThrustEnvelope:
    """The achievable (tau_u, tau_r) polygon of a thruster layout (module doc). ValueError if degenerate."""
    if not thrusters:
        raise ValueError("thrusters: the vessel file has no thruster layout (the envelope needs one)")
    if len(thrusters) > MAX_THRUSTERS:
        raise ValueError(f"thrusters: the envelope takes at most {MAX_THRUSTERS} thrusters, got {len(thrusters)}")
    B = configuration_matrix(thrusters)
    lo = np.array([-t.max_reverse for t in thrusters], dtype=float)
    hi = np.array([t.max_forward for t in thrusters], dtype=float)
    sway = bool(np.linalg.matrix_rank(B) == 3)  # the allocator's rule (ThrustAllocator.sway)
    pts = _vertices(B, lo, hi, sway)
    scale = max(max(abs(p[0]), abs(p[1])) for p in pts) if pts else 0.0
    hull = _hull(pts, 1e-12 * scale * scale) if scale > 0.0 else []
    if len(hull) < 3:
        raise ValueError(
            "thrusters: the layout's achievable (tau_u, tau_r) set has no area (it cannot give surge force "
            "and yaw moment independently in both directions)"
        )
    planes = []
    for p, q in zip(hull, hull[1:] + hull[:1], strict=True):
        a, b = q[1] - p[1], -(q[0] - p[0])  # outward normal of a counter-clockwise edge
        norm = math.hypot(a, b)
        a, b = a / norm, b / norm
        a = 0.0 if abs(a) < 1e-12 else a  # an edge at constant tau_r: the yaw range holds it
        b = 0.0 if abs(b) < 1e-12 else b
        planes.append((a, b, a * p[0] + b * p[1]))
    return ThrustEnvelope(tuple(hull), tuple(planes), sway)


@scalar
def saturate_onto(tau_u: float, tau_r: float, E: tuple[float, ...]) -> tuple[float, float, bool, bool]:
    """(tau_u, tau_r) saturated onto the packed envelope ``E``, yaw first, and whether each axis moved.

    tau_r is clamped to E's yaw range, then tau_u to the polygon's chord at that tau_r (module doc).
    """
    sr = min(max(tau_r, E[0]), E[1])
    lo = -math.inf
    hi = math.inf
    for i in range(ENVELOPE_EDGES):
        a = E[2 + 3 * i]
        if a > 0.0:
            hi = min(hi, (E[4 + 3 * i] - E[3 + 3 * i] * sr) / a)
        elif a < 0.0:
            lo = max(lo, (E[4 + 3 * i] - E[3 + 3 * i] * sr) / a)
    if lo > hi:  # a vertex, the chord lost to rounding
        lo = hi = 0.5 * (lo + hi)
    su = min(max(tau_u, lo), hi)
    return su, sr, su != tau_u, sr != tau_r
