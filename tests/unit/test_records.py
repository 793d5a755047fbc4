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


def test_an_iqv_sample_reads_named_records() -> None:
    """iqv_sampled takes its options, states, measurement and reference as records: the controller's
    options are its kernel arguments by name, Desired names the reference it reads, and one sample from
    records is the controller's sampled_step."""
    from iqv_controller.iqv import Desired, IqvController, IqvOptions, IqvStates, Measured, iqv_sampled
    from iqv_trajectory.reference import derive_reference
    from iqv_trajectory.trajectories import Cycloid

    vessel = load_vessel(resolve_config_file("kambara.yaml", "vessels"))
    ctrl = IqvController(
        vessel.scaled(0.8),
        IqvGains(gamma_mode="bounds"),
        limits=(40.0, 8.0),
        sampled_order="act_then_update",
        uncertainty=0.2,
    )
    options = ctrl.options(0.05)
    assert isinstance(options, IqvOptions) and options is ctrl.options(0.05) and options.dt == 0.05
    args = ctrl.kernel_arguments()
    assert {k: getattr(options, k) for k in IqvOptions._fields if k != "dt"} == {
        k: args[k] for k in IqvOptions._fields if k != "dt"
    }
    assert (options.w_ratio, options.act_first, options.zero_init) == (0.2 / 0.8, True, False)
    ref = derive_reference(12.0, Cycloid().sample(12.0))
    d = Desired.of(ref)
    assert (d.x_d, d.y_d, d.psi_d, d.u_d, d.r_d_dot, d.x1_d, d.y1_d) == (
        ref.x_d,
        ref.y_d,
        ref.psi_d,
        ref.u_d,
        ref.r_d_dot,
        ref.path.x1,
        ref.path.y1,
    )
    states = IqvStates(0.3, -0.1, 2.0, 0.5)
    m = Measured(0.5, 9.0, 0.2, 0.4, 0.05, 0.01)
    out = ctrl.sampled_step(*m, ref, states, 0.05)
    e, cmd, new = iqv_sampled(ctrl._G, ctrl._P, options, False, states, m, d, False, False)
    assert (cmd[0], cmd[1], cmd[4], cmd[5]) == (out.tau_u, out.tau_r, out.S1, out.S2)
    assert new == out.states and e[5] == out.errors.zeta_1d
    assert new != tuple(states)  # the states moved
