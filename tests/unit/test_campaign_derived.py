"""A plant_scale campaign's runs built from their cell, validated once (Campaign.scenario).

The reference is the full path, ``scenario_from_dict`` of the run's expanded mapping: every field of
the scenario (the plant bit for bit, the design, the manifest) and every factor column must be its,
and a run the full path refuses must be refused with the same message.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from iqv_metrics.campaigns.spec import load_campaign
from iqv_metrics.scenario import scenario_from_dict
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]


def full_path(campaign, index):  # the reference: the mapping validated as a whole
    data, columns = campaign.expand(index)
    return scenario_from_dict(data, campaign.base_of(index)[1], where=f"run {index}", owned=True), columns


def assert_same(campaign, indices) -> None:
    for i in indices:
        derived, columns = campaign.scenario(i)
        reference, ref_columns = full_path(campaign, i)
        assert columns == ref_columns
        assert list(columns) == list(ref_columns)
        assert derived == reference, f"run {i}"
        assert derived.raw == reference.raw and list(derived.raw) == list(reference.raw)
        assert np.array(tuple(derived.vessel.packed)).tobytes() == np.array(tuple(reference.vessel.packed)).tobytes()
        assert (derived.model_vessel is None) == (reference.model_vessel is None)
        assert derived.design_vessel == reference.design_vessel


def test_shipped_plant_campaign_equals_the_full_path() -> None:
    c = load_campaign(ROOT / "config/campaigns/plant_perturbation.yaml")
    assert_same(c, range(0, c.total, max(1, c.total // 40)))


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


def test_grid_cells_vessel_blocks_and_no_random_factor(tmp_path: Path) -> None:
    # a grid over the controller and the damping model, a vessel block with its own plant_scale (the
    # draws multiply it), a second base whose vessel is a bare file name, and a campaign without draws
    c = load_campaign(
        write(
            tmp_path,
            "name: g\nseed: 3\nruns: 3\n"
            "set: {duration: 2.0, vessel: {file: kambara.yaml, plant_scale: {m11: 1.5}}}\n"
            "grid:\n  scenario: [kambara_cycloid_var.yaml, sirene_cycloid_const.yaml]\n"
            "  controller.W: [0.0, 0.2]\n  vessel.damping_model: [full, linear]\n"
            "random:\n  plant_scale: {params: [m11, X_u, N_r], dist: normal, mean: 0.0, std: 0.05}\n",
        )
    )
    assert_same(c, range(c.total))
    bare = load_campaign(
        write(
            tmp_path, "name: b\nbase: sirene_cycloid_const.yaml\nset: {duration: 2.0, vessel: sirene.yaml}\nruns: 2\n"
        )
    )
    assert isinstance(bare.expand(0)[0]["vessel"], str)
    assert_same(bare, range(bare.total))


@pytest.mark.parametrize("kind", ["overflow", "not positive"])
def test_a_refused_run_is_refused_as_the_full_path_refuses_it(tmp_path: Path, kind: str) -> None:
    m11 = load_vessel(ROOT / "config/vessels/kambara.yaml").m11
    if kind == "overflow":  # the cell's m11 just inside float range (1.7e308): a factor above ~1.057 overflows it
        seed, sets, dist = 4, f"vessel.plant_scale.m11: {1.7e308 / m11!r}", "uniform, low: -0.1, high: 0.1"
    else:  # a factor 1 + draw <= 0 (draw <= -1: a sixth of the draws): plant_scale's own rule refuses it
        seed, sets, dist = 6, "vessel.damping_model: linear", "normal, mean: -0.5, std: 0.5"
    c = load_campaign(  # (load_campaign builds run 0: these seeds draw a valid one)
        write(
            tmp_path,
            f"name: o\nbase: kambara_cycloid_var.yaml\nseed: {seed}\nruns: 12\n"
            f"set: {{duration: 2.0, {sets}}}\n"
            f"random:\n  plant_scale: {{params: [m11], dist: {dist}}}\n",
        )
    )
    refused = 0
    for i in range(c.total):
        try:
            reference = full_path(c, i)[0]
        except ValueError as exc:
            refused += 1
            with pytest.raises(ValueError) as derived:
                c.scenario(i)
            assert str(derived.value) == str(exc)
            assert str(exc).startswith(f"run {i}.vessel.plant_scale.m11")
        else:
            assert c.scenario(i)[0] == reference
    assert 0 < refused < c.total  # both kinds of run were compared


def test_pickled_campaign_leaves_its_cells_behind() -> None:
    c = load_campaign(ROOT / "config/campaigns/plant_perturbation.yaml")
    c.scenario(1)
    assert "_cells" in c.__dict__
    copy = pickle.loads(pickle.dumps(c))
    assert "_cells" not in copy.__dict__
    assert (copy.text, copy.total, copy.bases) == (c.text, c.total, c.bases)
    for i in (1, c.total - 1):
        a, b = copy.scenario(i)[0], c.scenario(i)[0]
        assert a == b and np.array_equal(a.vessel.packed, b.vessel.packed)
