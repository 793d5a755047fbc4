"""Controller latency (odometry received -> wrench published) as streaming quantiles in bounded memory."""

from __future__ import annotations

import math


class LatencyHistogram:
    """Streaming quantiles in bounded memory: log-spaced bins, O(1) per sample.

    ``bins_per_octave`` bins per factor 2 between ``lo`` and ``hi`` (s); a
    quantile is exact to within one bin, a relative error of at most
    2**(1/bins_per_octave) - 1 (2.2 % at 32), and never outside [min, max].
    Quantiles follow numpy's default (linear) rank q (n - 1).
    """

    def __init__(self, lo: float = 1e-7, hi: float = 100.0, bins_per_octave: int = 32) -> None:
        self.lo, self.k = lo, bins_per_octave
        self._log_lo = math.log2(lo)
        self.n_bins = math.ceil(math.log2(hi / lo) * bins_per_octave)
        self.counts = [0] * (self.n_bins + 2)  # [below lo, bins..., above hi]
        self.count = 0
        self.min = math.inf
        self.max = -math.inf

    def add(self, x: float) -> None:
        if not x > self.lo:  # also NaN
            i = 0
        else:
            i = min(1 + int((math.log2(x) - self._log_lo) * self.k), self.n_bins + 1)
        self.counts[i] += 1
        self.count += 1
        if x < self.min:
            self.min = x
        if x > self.max:
            self.max = x

    def _edge(self, j: float) -> float:
        return self.lo * 2.0 ** (j / self.k)

    def quantile(self, q: float) -> float:
        if self.count == 0:
            return math.nan
        rank = q * (self.count - 1)  # 0-based
        seen = 0
        for i, c in enumerate(self.counts):
            if c and seen + c > rank:
                if i == 0:
                    return self.min
                if i == self.n_bins + 1:
                    return self.max
                f = (rank - seen + 0.5) / c  # position inside the bin, geometric
                return min(max(self._edge(i - 1 + f), self.min), self.max)
            seen += c
        return self.max
