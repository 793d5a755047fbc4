"""The typed records the shared @scalar equations take, and the kernel layout built from them.

The records are NamedTuples (numba compiles them): their fields name what the equations read
(``P.m22``, ``G.lambda_1``) in the order the packed rows hold them, and the batch kernel's float
offsets follow from their lengths, so no offset is kept by hand.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from iqv_controller.cl import CL_GAIN_ORDER, ClGains, ClGainValues
from iqv_controller.iqv import IQV_GAIN_ORDER, IqvGains, IqvGainValues, sliding_surfaces
from iqv_metrics.offline import layout
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.envelope import ENVELOPE_FLOATS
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
    widths = {
        layout.F_PLANT: n_hull,
        layout.F_NOMINAL: n_hull,
        layout.F_GAINS: n_gains,
        layout.F_SENSORS: len(layout.SensorValues._fields),
        layout.F_ENVELOPE: ENVELOPE_FLOATS,
        layout.F_START: 6,
        layout.I_TERMS: 3,
    }
    for row, size in ((layout.FLOATS, layout.N_FLOAT), (layout.INTS, layout.N_INT)):
        blocks = sorted(row.widths.items())
        assert blocks[0][0] == 0 and row.size == size
        for (start, width), (nxt, _) in zip(blocks, blocks[1:], strict=False):
            assert start + width == nxt, f"{row.names[start]}: the blocks must follow one another without a gap"
        assert blocks[-1][0] + blocks[-1][1] == size
    for offset, width in widths.items():
        row = layout.INTS if offset == layout.I_TERMS else layout.FLOATS
        assert row.widths[offset] == width, row.names[offset]
    # every offset the loop and the packer name is a block of its own row
    names = [k for k in vars(layout) if k[:2] in ("F_", "I_") and k[2:].isupper()]
    starts = {getattr(layout, k) for k in names if k.startswith("F_")}
    assert starts == set(layout.FLOATS.widths) and {getattr(layout, k) for k in names if k.startswith("I_")} == set(
        layout.INTS.widths
    )


def test_a_block_is_written_within_its_width_and_by_its_start() -> None:
    row = np.zeros(layout.N_FLOAT)
    layout.FLOATS.put(row, layout.F_DT, 0.05)
    layout.FLOATS.put(row, layout.F_GAINS, (1.0,) * len(ClGainValues._fields))  # CL's gains in the first slots
    assert row[layout.F_DT] == 0.05 and row[layout.F_GAINS : layout.F_GAINS + 7].tolist() == [1.0] * 7
    assert row[layout.F_GAINS + 7 : layout.F_PATH].tolist() == [0.0] * (layout.F_PATH - layout.F_GAINS - 7)
    with pytest.raises(ValueError, match="block start holds 6 values, got 7"):
        layout.FLOATS.put(row, layout.F_START, (0.0,) * 7)
    with pytest.raises(ValueError, match="no block starts at"):
        layout.FLOATS.put(row, layout.F_START + 1, 0.0)
    with pytest.raises(ValueError, match="block dt holds 1 values, got 2"):
        layout.FLOATS.put(row, layout.F_DT, (0.05, 0.1))
    with pytest.raises(ValueError, match="block start holds 6 values, got one"):
        layout.FLOATS.put(row, layout.F_START, 1.0)
    ints = np.zeros(layout.N_INT, dtype=np.int64)
    layout.INTS.put_values(ints, {layout.I_STEPS: 100, layout.I_WATER: True})
    assert (ints[layout.I_STEPS], ints[layout.I_WATER]) == (100, 1) and ints.sum() == 101
    with pytest.raises(ValueError, match=r"not blocks of one value: terms \(3 values\)"):
        layout.INTS.put_values(ints, {layout.I_STEPS: 1, layout.I_TERMS: 2})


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


def test_the_packer_writes_each_block_by_its_name() -> None:
    """A packed run holds, at each named block, the scenario's own values (read here from the scenario)."""
    from iqv_metrics.offline import batch
    from iqv_metrics.scenario import load_scenario

    sets = ["dt=0.01", "control_period=0.05", "sensors={seed: 7, position_noise: 0.1, position_drift: 0.2}"]
    sc = load_scenario("sirene_cycloid_var.yaml", ["coupling=sampled", "duration=2.0", *sets])
    packed = batch.pack([sc])
    f, k = packed.floats[0], packed.ints[0]

    def block(offset: int) -> list[float]:
        return f[layout.FLOATS.span(offset)].tolist()

    assert block(layout.F_PLANT) == list(sc.vessel.packed)
    assert block(layout.F_START) == [*sc.start_pose, *sc.start_velocity]
    lim = sc.vessel.limits
    assert [f[layout.F_U_MAX], f[layout.F_V_MAX], f[layout.F_TAU_U_MAX], f[layout.F_TAU_R_MAX]] == [
        lim.u_max,
        lim.v_max,
        lim.tau_u_max,
        lim.tau_r_max,
    ]
    assert (f[layout.F_DT], k[layout.I_STEPS], k[layout.I_CTRL_STEPS]) == (0.01, sc.steps, 5)
    sp = sc.sensors
    assert sp is not None and block(layout.F_SENSORS) == [getattr(sp, n) for n in layout.SensorValues._fields]
    assert (sp.position_noise, sp.position_drift) == (0.1, 0.2) and 0.0 < sp.drift_a < 1.0
    assert (k[layout.I_SENSING], k[layout.I_SEED]) == (1, 7)
    assert block(layout.F_BIAS) == [sc.disturbance.f_u.bias, sc.disturbance.f_v.bias, sc.disturbance.f_r.bias]
    assert k[layout.INTS.span(layout.I_TERMS)].tolist() == [
        len(sc.disturbance.f_u.terms),
        len(sc.disturbance.f_v.terms),
        len(sc.disturbance.f_r.terms),
    ]
