"""The loop's imperfections between the plant and the controller: what the controller measures, and when.

One home for the measurement model that the offline engine, the batch kernel and
vessel_sim_node apply alike (docs/simulator.md, Sensors and the control period):

- **noise**: white Gaussian noise on x, y (``position_noise``, m, each axis),
  psi (``heading_noise``, rad), u, v (``velocity_noise``, m/s) and r
  (``yaw_rate_noise``, rad/s), and a first-order Gauss-Markov drift on x and y
  (``position_drift``, m, its stationary standard deviation, with correlation
  time ``position_drift_tau``, s), sampled on the plant grid t_j = j dt:

      b_0 = sigma_b w_0,   b_j = a b_{j-1} + sigma_b sqrt(1 - a^2) w_j,   a = exp(-dt / tau)

  so b_j is stationary with standard deviation sigma_b at every step;
- **latency**: the measurement delivered at step k is the one taken at step
  j = max(k - L, 0), L = latency / dt a whole number of plant steps;
- **dropped samples**: at a controller sample k > 0 the measurement is lost
  with probability ``dropout``; the controller then gets the last delivered
  measurement again (what a driver holding its last fix sends);
- **control period**: the controller samples every m = control_period / dt
  plant steps (a whole number) and its command is held in between.

Random numbers come from a counter-based generator, not from a stream with
state: the normal w of (seed, step, channel) is a hash of those three integers
(``noise_normal``: a 32-bit integer mixer chained over the inputs, two 53-bit
uniforms, Box-Muller), so any consumer computes the same sample for the same
(seed, step, channel) in any order, in Python or compiled by numba (the
functions are ``@scalar``; the products mod 2^32 go through 16-bit halves, so
no integer overflows in either). Noise of the measurement taken
at step j uses step j; each signal has its own channel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, Field

MASK32 = 0xFFFFFFFF
#: The channels of the generator (one per random signal); a normal uses 4 hashes: 4 channel words each.
CH_X, CH_Y, CH_PSI, CH_U, CH_V, CH_R, CH_DRIFT_X, CH_DRIFT_Y, CH_DROP = range(9)
#: Tolerance of "a whole number of plant steps" (relative to dt).
STEP_TOLERANCE = 1e-6

SENSORS = Block(
    "sensors",
    (
        Field(
            "seed",
            0,
            "",
            "Seed of the noise and the dropped samples (same seed, same run).",
            kind="integer",
            minimum=0,
            maximum=MASK32,
        ),
        Field(
            "position_noise",
            0.0,
            "m",
            "White noise on x and y (standard deviation, each axis).",
            minimum=0.0,
            maximum=1e3,
        ),
        Field(
            "position_drift",
            0.0,
            "m",
            "First-order Gauss-Markov drift on x and y (stationary standard deviation, each axis).",
            minimum=0.0,
            maximum=1e3,
        ),
        Field(
            "position_drift_tau",
            60.0,
            "s",
            "Correlation time of the position drift.",
            minimum=0.0,
            exclusive_minimum=True,
            maximum=1e6,
        ),
        Field(
            "heading_noise",
            0.0,
            "rad",
            "White noise on the heading psi (standard deviation; SI: 0.5 deg = 0.00873 rad).",
            minimum=0.0,
            maximum=math.pi,
        ),
        Field(
            "velocity_noise",
            0.0,
            "m/s",
            "White noise on u and v (standard deviation, each).",
            minimum=0.0,
            maximum=100.0,
        ),
        Field("yaw_rate_noise", 0.0, "rad/s", "White noise on r (standard deviation).", minimum=0.0, maximum=10.0),
        Field(
            "latency",
            0.0,
            "s",
            "Age of the measurement the controller gets: a whole number of plant steps dt (within 1e-6 dt).",
            minimum=0.0,
            maximum=10.0,
        ),
        Field(
            "dropout",
            0.0,
            "1",
            "Probability that a controller sample's measurement is lost (the last one "
            "is repeated); the first sample is never lost.",
            minimum=0.0,
            maximum=0.99,
        ),
    ),
    "What the controller measures (absent: the true state, at once).",
)

#: The control period, a scenario key and a simulator node parameter (iqv_vessel_sim.sim.settings).
CONTROL_PERIOD = Field(
    "control_period",
    0.0,
    "s",
    "Controller sample period: a whole number of plant steps dt (within 1e-6 dt); the command is held "
    "in between. 0: every plant step. The duration must be a whole number of control periods.",
    minimum=0.0,
    maximum=10.0,
)


def whole_steps(value: float, dt: float, where: str) -> int:
    """value / dt as an integer, or a ValueError naming ``where`` when it is not a whole number of steps."""
    n = int(round(value / dt))
    if abs(n * dt - value) > STEP_TOLERANCE * dt:
        raise ValueError(f"{where}: expected a whole number of plant steps dt = {dt:g} s, got {value:g} s")
    return n


def control_steps(control_period: float, dt: float, where: str = "control_period") -> int:
    """m = control_period / dt (>= 1; 0 means every step)."""
    if control_period == 0.0:
        return 1
    m = whole_steps(control_period, dt, where)
    if m < 1:
        raise ValueError(f"{where}: expected 0 or at least one plant step dt = {dt:g} s, got {control_period:g} s")
    return m


@dataclass(frozen=True)
class SensorSpec:
    """A validated ``sensors`` block on a plant step dt (standard deviations in SI units)."""

    seed: int
    position_noise: float  # m
    position_drift: float  # m
    position_drift_tau: float  # s
    heading_noise: float  # rad
    velocity_noise: float  # m/s
    yaw_rate_noise: float  # rad/s
    latency_steps: int  # L
    dropout: float  # probability
    dt: float  # s

    @property
    def drift_a(self) -> float:
        """a = exp(-dt / tau) of the drift recursion."""
        return math.exp(-self.dt / self.position_drift_tau)

    @property
    def drift_q(self) -> float:
        """sigma_b sqrt(1 - a^2) (m): the drive of the drift recursion."""
        a = self.drift_a
        return self.position_drift * math.sqrt(1.0 - a * a)

    def to_dict(self) -> dict[str, Any]:
        """The block as a mapping (the manifest and the node parameters)."""
        return {
            "seed": self.seed,
            "position_noise": self.position_noise,
            "position_drift": self.position_drift,
            "position_drift_tau": self.position_drift_tau,
            "heading_noise": self.heading_noise,
            "velocity_noise": self.velocity_noise,
            "yaw_rate_noise": self.yaw_rate_noise,
            "latency": self.latency_steps * self.dt,
            "dropout": self.dropout,
        }


def sensor_spec(cfg: Mapping[str, Any] | None, dt: float, where: str = "sensors") -> SensorSpec | None:
    """The ``sensors`` block validated (None: absent, the controller gets the true state at once)."""
    if cfg is None:
        return None
    c = SENSORS.validate(cfg, where)
    return SensorSpec(
        seed=c["seed"],
        position_noise=c["position_noise"],
        position_drift=c["position_drift"],
        position_drift_tau=c["position_drift_tau"],
        heading_noise=c["heading_noise"],
        velocity_noise=c["velocity_noise"],
        yaw_rate_noise=c["yaw_rate_noise"],
        latency_steps=whole_steps(c["latency"], dt, f"{where}.latency"),
        dropout=c["dropout"],
        dt=dt,
    )


# --- the counter-based generator (@scalar: the batch kernel compiles the same functions) ------------------
@scalar
def mul32(x: int, c: int) -> int:
    """(x c) mod 2^32 of x, c in [0, 2^32), through 16-bit halves: no product reaches 2^49, so a 64-bit
    integer (numba's, numpy's) never overflows and Python's exact integers give the same bits."""
    lo = (x & 0xFFFF) * c
    hi = ((x >> 16) * c) & 0xFFFF
    return (lo + (hi << 16)) & 0xFFFFFFFF


@scalar
def mix32(x: int) -> int:
    """A 32-bit integer mixer (lowbias32, C. Wellons): a bijection of [0, 2^32) with good avalanche."""
    x = x & 0xFFFFFFFF
    x ^= x >> 16
    x = mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@scalar
def noise_hash(seed: int, step: int, word: int) -> int:
    """A 32-bit hash of (seed, step, word): the mixer chained over the three inputs."""
    h = mix32((seed & 0xFFFFFFFF) ^ 0x9E3779B9)
    h = mix32(h ^ (step & 0xFFFFFFFF))
    h = mix32(h ^ ((step >> 32) & 0xFFFFFFFF) ^ 0x85EBCA6B)
    return mix32(h ^ (word & 0xFFFFFFFF))


@scalar
def noise_uniform(seed: int, step: int, word: int) -> float:
    """A uniform in [0, 1) with 53 random bits from two hashes (words 2 word, 2 word + 1)."""
    hi = noise_hash(seed, step, 2 * word) >> 5  # 27 bits
    lo = noise_hash(seed, step, 2 * word + 1) >> 6  # 26 bits
    return (hi * 67108864.0 + lo) / 9007199254740992.0


@scalar
def noise_normal(seed: int, step: int, channel: int) -> float:
    """A standard normal of (seed, step, channel) by Box-Muller (uniforms of words 2 channel, 2 channel + 1)."""
    u1 = 1.0 - noise_uniform(seed, step, 2 * channel)  # (0, 1]: log(u1) is finite
    u2 = noise_uniform(seed, step, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@scalar
def gauss_markov(seed: int, step: int, channel: int, previous: float, sigma: float, a: float, q: float) -> float:
    """The drift at ``step``: sigma w_0 at step 0, else a previous + q w_step (module doc)."""
    if sigma == 0.0:
        return 0.0
    w = noise_normal(seed, step, channel)
    if step == 0:
        return sigma * w
    return a * previous + q * w


@scalar
def noisy(value: float, sigma: float, seed: int, step: int, channel: int) -> float:
    """value + sigma w(seed, step, channel); exactly value when sigma is 0."""
    if sigma == 0.0:
        return value
    return value + sigma * noise_normal(seed, step, channel)


@scalar
def measurement(
    seed: int,
    step: int,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    drift_x: float,
    drift_y: float,
    sigma_pos: float,
    sigma_psi: float,
    sigma_vel: float,
    sigma_r: float,
) -> tuple[float, float, float, float, float, float]:
    """The measurement taken at ``step`` of the true state there (x..r) with that step's drift (m)."""
    return (
        noisy(x + drift_x, sigma_pos, seed, step, CH_X),
        noisy(y + drift_y, sigma_pos, seed, step, CH_Y),
        noisy(psi, sigma_psi, seed, step, CH_PSI),
        noisy(u, sigma_vel, seed, step, CH_U),
        noisy(v, sigma_vel, seed, step, CH_V),
        noisy(r, sigma_r, seed, step, CH_R),
    )


@scalar
def sample_dropped(seed: int, step: int, dropout: float) -> bool:
    """Whether the controller sample at ``step`` loses its measurement (never the first, step 0)."""
    return step > 0 and dropout > 0.0 and noise_uniform(seed, step, 2 * CH_DROP) < dropout


# --- the model as a stream: the engine and vessel_sim_node ----------------------------------------------
class SensorStream:
    """The measurements of one run, step by step (``observe`` every plant step, ``measure`` at samples).

    Both calls are idempotent for the same step (the simulator re-publishes t_0 during its handshake).
    """

    def __init__(self, spec: SensorSpec) -> None:
        self.spec = spec
        self._a, self._q = spec.drift_a, spec.drift_q
        self._size = spec.latency_steps + 1
        self._ring: list[tuple[float, ...]] = [()] * self._size  # (x, y, psi, u, v, r, b_x, b_y) of a step
        self._observed = -1
        self._drift = (0.0, 0.0)
        self._measured = -1
        self._held: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def observe(self, k: int, s: Sequence[float]) -> None:
        """The true state at step k (k = the last observed + 1, or the same k again)."""
        if k == self._observed:
            return
        if k != self._observed + 1:
            raise ValueError(f"sensors: step {k} observed after step {self._observed}")
        sp = self.spec
        bx = gauss_markov(sp.seed, k, CH_DRIFT_X, self._drift[0], sp.position_drift, self._a, self._q)
        by = gauss_markov(sp.seed, k, CH_DRIFT_Y, self._drift[1], sp.position_drift, self._a, self._q)
        self._drift = (bx, by)
        self._ring[k % self._size] = (s[0], s[1], s[2], s[3], s[4], s[5], bx, by)
        self._observed = k

    def measure(self, k: int) -> tuple[float, float, float, float, float, float]:
        """The measurement the controller gets at sample step k (latency, noise, a dropped sample held)."""
        if k == self._measured:
            return self._held
        sp = self.spec
        if not sample_dropped(sp.seed, k, sp.dropout):
            j = max(k - sp.latency_steps, 0)
            x, y, psi, u, v, r, bx, by = self._ring[j % self._size]
            self._held = measurement(
                sp.seed, j, x, y, psi, u, v, r, bx, by,
                sp.position_noise, sp.heading_noise, sp.velocity_noise, sp.yaw_rate_noise,
            )  # fmt: skip
        self._measured = k
        return self._held
