"""The bench's reference kernel (tools/kernel_reference.py) computes the batch kernel's closed loop.

It is a yardstick for the kernel's speed (``benchmark.py kernel-reference``), written from the equations
without the project's functions: its columns must agree with the kernel's (which equal the engine's) to
rounding, or the speed comparison would compare different work. Long tier: both compile (~15-60 s).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))

pytestmark = pytest.mark.full


def _runs(tmp: Path, n: int, extra: str = "") -> list[Any]:
    """n runs of the paper's scenario, 60 s, the plant perturbed by +-10 % per run."""
    from iqv_metrics.campaigns.spec import load_campaign

    base = ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml"
    path = tmp / "ref.yaml"
    path.write_text(
        f"name: ref\nbase: {base}\nseed: 5\nruns: {n}\nset: {{duration: 60.0{extra}}}\n"
        "random:\n  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}\n"
    )
    c = load_campaign(path)
    return [c.scenario(i)[0] for i in range(n)]


def test_reference_agrees_with_the_kernel(tmp_path: Path) -> None:
    import kernel_reference as kr

    from iqv_metrics.offline import batch
    from iqv_metrics.offline import layout as L

    if batch.disabled_reason():
        pytest.skip(batch.disabled_reason() or "")
    runs = _runs(tmp_path, 12)
    ours = kr.run(kr.from_scenarios(runs))
    own = kr.run(kr.from_scenarios(runs), shared=False)
    columns = [list(L.OUTPUT_COLUMNS).index(name) for name in kr.OUTPUT]
    kernel = batch.run_packed(batch.pack(runs), threads=1)[:, columns]
    same, gone, worst = kr._agreement(ours, kernel)
    assert same, "the same runs diverge at the same step"
    assert gone < len(runs), "some runs must finish for the metrics to be compared"
    assert worst <= kr.AGREEMENT, worst
    # the tables change where the signals come from, not their values
    assert np.array_equal(ours, own, equal_nan=True)
    # and the tolerance can fail: the runs' plants in the reverse order give other metrics
    swapped = kr.from_scenarios(runs)
    swapped.hull = swapped.hull[::-1].copy()
    assert not np.allclose(kr.run(swapped)[:, :-1], kernel[:, :-1], rtol=kr.AGREEMENT, atol=0.0, equal_nan=True)


def test_reference_refuses_what_it_does_not_cover(tmp_path: Path) -> None:
    import kernel_reference as kr

    with pytest.raises(ValueError, match="outside the loop it covers"):
        kr.from_scenarios(_runs(tmp_path, 2, ", coupling: continuous"))
