"""Agreement of two rankings of the same gain sets: Spearman's rho and Kendall's tau with p-values.

For n gain sets with scores x_i (the tools' prediction) and y_i (the loop that was run), both
lower = better:

    rho = Pearson correlation of the ranks (average ranks for ties); without ties
          rho = 1 - 6 sum d_i^2 / (n (n^2 - 1)), d_i the difference of the two ranks of set i
    tau = (C - D) / sqrt((C + D + T_x)(C + D + T_y))       (tau-b; C, D concordant and discordant pairs,
                                                           T_x, T_y pairs tied in x only, in y only)

p-values are two-sided, for the null hypothesis of no association (every pairing of the two
lists equally likely). For rho with n <= EXACT_MAX_N the p-value is exact: the share of the n!
pairings whose |rho| reaches the observed one (scipy.stats.spearmanr's Student-t approximation
gives p = 0 for rho = 1 at any n, which for 3 gain sets overstates the evidence: the exact value
is 1/3); above it, spearmanr's. For tau, scipy.stats.kendalltau's (exact for small n without
ties, the normal approximation otherwise). Pure: numpy and scipy only.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: largest n whose Spearman p-value is counted over all n! pairings (9! = 362,880)
EXACT_MAX_N = 9


@dataclass(frozen=True)
class RankAgreement:
    """How well one ranking predicts another (module docstring)."""

    n: int
    rho: float  # Spearman's rank correlation
    rho_p: float  # two-sided p-value of rho
    tau: float  # Kendall's tau-b
    tau_p: float  # two-sided p-value of tau

    def as_dict(self) -> dict[str, float]:
        return {"n": self.n, "rho": self.rho, "rho_p": self.rho_p, "tau": self.tau, "tau_p": self.tau_p}

    def describe(self) -> str:
        return (
            f"Spearman rho = {self.rho:.3f} (p = {self.rho_p:.3g}), "
            f"Kendall tau = {self.tau:.3f} (p = {self.tau_p:.3g}), n = {self.n}"
        )


def rank_agreement(predicted: Sequence[float], observed: Sequence[float], where: str = "scores") -> RankAgreement:
    """Spearman's rho and Kendall's tau-b of two score lists over the same items, with two-sided p-values.

    Raises ValueError (naming ``where``) for lists of different lengths, fewer than 3 items,
    non-finite scores, or a list whose scores are all equal (no ranking to compare)."""
    from scipy import stats

    x, y = [float(v) for v in predicted], [float(v) for v in observed]
    if len(x) != len(y):
        raise ValueError(f"{where}: expected two score lists of the same length, got {len(x)} and {len(y)}")
    if len(x) < 3:
        raise ValueError(f"{where}: expected at least 3 gain sets to rank, got {len(x)}")
    for name, values in (("predicted", x), ("observed", y)):
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where}: {name} scores must be finite, got {values}")
        if len(set(values)) == 1:
            raise ValueError(f"{where}: {name} scores are all equal ({values[0]}): no ranking to compare")
    rho = stats.spearmanr(x, y)
    rho_p = exact_spearman_p(x, y) if len(x) <= EXACT_MAX_N else float(rho.pvalue)
    tau = stats.kendalltau(x, y)
    return RankAgreement(len(x), float(rho.statistic), rho_p, float(tau.statistic), float(tau.pvalue))


def exact_spearman_p(x: Sequence[float], y: Sequence[float]) -> float:
    """Two-sided p of Spearman's rho by enumeration: the share of all pairings of y's ranks with x's
    whose |rho| is at least the observed |rho| (average ranks for ties, so ties are handled)."""
    from scipy import stats

    rx, ry = stats.rankdata(x), stats.rankdata(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    scale = math.sqrt(float(rx @ rx) * float(ry @ ry))
    observed = abs(float(rx @ ry)) / scale
    perms = np.array(list(itertools.permutations(range(len(ry)))), dtype=np.intp)
    rhos = np.abs(ry[perms] @ rx) / scale
    return float(np.mean(rhos >= observed - 1e-12))


def ranks(values: Sequence[float]) -> list[float]:
    """1-based ranks, lowest value first; ties get their average rank (as Spearman's rho uses them)."""
    from scipy import stats

    return [float(r) for r in stats.rankdata([float(v) for v in values])]
