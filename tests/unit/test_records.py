"""The typed records the shared @scalar equations take, and the kernel layout built from them.

The records are NamedTuples (numba compiles them): their fields name what the equations read
(``P.m22``, ``G.lambda_1``) in the order the packed rows hold them, and the batch kernel's float
offsets follow from their lengths, so no offset is kept by hand.
"""

from __future__ import annotations

import dataclasses

from iqv_controller.cl import CL_GAIN_ORDER, ClGains, ClGainValues
from iqv_controller.iqv import IQV_GAIN_ORDER, IqvGains, IqvGainValues, sliding_surfaces
from iqv_metrics.offline import layout
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import PACKED_KEYS, HullValues, load_vessel, n3_of


def test_records_name_the_packed_values_in_order() -> None:
    vessel = load_vessel(resolve_config_file("sirene.yaml", "vessels"))
    P = vessel.packed
    assert isinstance(P, HullValues) and P._fields == PACKED_KEYS
    assert [getattr(P, k) for k in PACKED_KEYS] == [float(getattr(vessel, k)) for k in PACKED_KEYS]
    assert n3_of(P) == vessel.N3 == vessel.m33 - vessel.m23**2 / vessel.m22  # eq. (6)
    gains = IqvGains(k_x=3.0, lambda_2=0.7, delta_2=0.05)
    G = gains.packed
    assert isinstance(G, IqvGainValues) and G._fields == IQV_GAIN_ORDER
    assert {k: getattr(G, k) for k in IQV_GAIN_ORDER} == {k: getattr(gains, k) for k in IQV_GAIN_ORDER}
    assert sliding_surfaces(G, 0.5, -0.25, 2.0, 4.0) == (0.5 + G.lambda_1 * 2.0, -0.25 + 0.7 * 4.0)  # (40), (49)
    cl = ClGains(hand_offset=1.5).packed
    assert isinstance(cl, ClGainValues) and cl._fields == CL_GAIN_ORDER and cl.hand_offset == 1.5
    assert set(CL_GAIN_ORDER) == {f.name for f in dataclasses.fields(ClGains)}


def test_the_kernel_layout_follows_from_the_records() -> None:
    n_hull, n_gains = len(HullValues._fields), max(len(IqvGainValues._fields), len(ClGainValues._fields))
    assert (layout.F_PLANT, layout.F_NOMINAL, layout.F_GAINS) == (0, n_hull, 2 * n_hull)
    assert layout.F_PATH == 2 * n_hull + n_gains
    floats = [
        (layout.F_PLANT, n_hull),
        (layout.F_NOMINAL, n_hull),
        (layout.F_GAINS, n_gains),
        (layout.F_PATH, 6),
        (layout.F_BIAS, 3),
        (layout.F_TAU_U_PLANT, 14),
        (layout.F_START, 6),
    ]
    for (start, size), (nxt, _) in zip(floats, floats[1:], strict=False):
        assert start + size == nxt, "the packed blocks must follow one another without a gap or an overlap"
    assert layout.F_L_E == layout.F_TAU_U_PLANT + 13 and layout.F_ENVELOPE == layout.F_START + 6
