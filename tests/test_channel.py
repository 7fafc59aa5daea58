"""Channel model: hand-computed values and properties over random geometry."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from rl_uav.physics import CandidateGainTable, ChannelConfig, uplink_rates
from rl_uav.physics.channel import dbm_to_watt, free_space_k0_db, los_probability, path_loss_db

MEAN = ChannelConfig(fading="none")


def test_k0_at_2ghz():
    # 20 log10(4 pi 2e9 / c) = 38.4684 dB: the "38.46 dB" quoted for 2 GHz
    assert free_space_k0_db(2e9) == pytest.approx(38.4684, abs=1e-4)


def test_los_probability_at_zenith_urban():
    a, b = 9.61, 0.16
    expected = 1.0 / (1.0 + a * math.exp(-b * (90.0 - a)))  # = 0.999975
    got = los_probability(torch.tensor(90.0, dtype=torch.float64), *ChannelConfig().los_ab)
    assert float(got) == pytest.approx(expected, rel=1e-12)
    assert float(got) == pytest.approx(0.999975, abs=1e-6)


def test_los_presets_and_direct_ab():
    assert ChannelConfig(los="suburban").los_ab == (4.88, 0.43)
    assert ChannelConfig(los="custom", los_a=5.0, los_b=0.3).los_ab == (5.0, 0.3)
    assert ChannelConfig(los="urban", los_b=0.2).los_ab == (9.61, 0.2)


def _hand_loss_db(horizontal, h=100.0):
    d = math.hypot(horizontal, h)
    theta = math.degrees(math.asin(h / d))
    p = 1 / (1 + 9.61 * math.exp(-0.16 * (theta - 9.61)))
    return 20 * math.log10(4 * math.pi * 2e9 / 299_792_458) + 25 * math.log10(d) + 0 * p + 20 * (1 - p)


def test_two_uav_three_user_sinr_and_rate_by_hand():
    # UAV 0 at (0,0), UAV 1 at (1000,0); users at (0,0), (100,0), (1000,0).
    uavs = torch.tensor([[0.0, 0.0], [1000.0, 0.0]], dtype=torch.float64)
    users = torch.tensor([[0.0, 0.0], [100.0, 0.0], [1000.0, 0.0]], dtype=torch.float64)
    up = uplink_rates(uavs, users, 100.0, MEAN)

    dist = [[0, 100, 1000], [1000, 900, 0]]  # horizontal UAV n -> user k
    loss = [[_hand_loss_db(x) for x in row] for row in dist]
    gain = [[10 ** (-l / 10) for l in row] for row in loss]
    serving = [0, 0, 1]  # nearest UAV has the lowest loss
    # power control: min(20, -90 + 0.9 L_serving + 10 log10(100)) dBm
    p_dbm = [min(20.0, -90 + 0.9 * loss[serving[k]][k] + 20) for k in range(3)]
    assert p_dbm[0] < 20 and p_dbm[1] < 20  # the cap is not what is being tested here
    p = [10 ** ((x - 30) / 10) for x in p_dbm]
    noise = 10 ** ((-90 - 30) / 10)
    # inter-cell interference: users 0 and 1 (UAV 0) see user 2; user 2 sees 0 and 1
    i0 = p[2] * gain[0][2]
    i2 = p[0] * gain[1][0] + p[1] * gain[1][1]
    sinr = [p[0] * gain[0][0] / (noise + i0), p[1] * gain[0][1] / (noise + i0), p[2] * gain[1][2] / (noise + i2)]
    rate = [20e6 / 2 * math.log2(1 + sinr[0]), 20e6 / 2 * math.log2(1 + sinr[1]), 20e6 / 1 * math.log2(1 + sinr[2])]

    assert up.serving.tolist() == serving
    assert up.tx_power_w.tolist() == pytest.approx(p, rel=1e-9)
    assert up.interference_w.tolist() == pytest.approx([i0, i0, i2], rel=1e-9)
    assert up.sinr.tolist() == pytest.approx(sinr, rel=1e-9)
    assert up.rate_bps.tolist() == pytest.approx(rate, rel=1e-9)
    assert not up.outage.any()


coord = st.floats(0, 1000, allow_nan=False, width=32)
geometry = st.tuples(
    st.lists(st.tuples(coord, coord), min_size=1, max_size=5),
    st.lists(st.tuples(coord, coord), min_size=1, max_size=20),
)


@settings(max_examples=60, deadline=None)
@given(geometry, st.sampled_from(["inter_cell", "co_channel", "all"]), st.integers(0, 2**31))
def test_rates_finite_nonnegative_and_outage_is_zero(geom, interference, seed):
    uavs, users = (torch.tensor(x, dtype=torch.float64) for x in geom)
    cfg = ChannelConfig(interference=interference)
    fading = torch.empty(len(uavs), len(users), dtype=torch.float64).exponential_(generator=torch.Generator().manual_seed(seed))
    up = uplink_rates(uavs, users, 100.0, cfg, fading)
    assert torch.isfinite(up.rate_bps).all() and (up.rate_bps >= 0).all()
    assert (up.rate_bps[up.outage] == 0).all()
    assert (up.rate_bps[~up.outage] > 0).all()
    assert torch.equal(up.outage, up.sinr < 10 ** (-1.5))


@settings(max_examples=60, deadline=None)
@given(st.tuples(coord, coord), st.tuples(coord, coord), st.floats(0.05, 0.95))
def test_snr_rises_as_the_uav_comes_closer(user, uav, frac):
    user_t = torch.tensor([user], dtype=torch.float64)
    far = torch.tensor([uav], dtype=torch.float64)
    if torch.dist(far, user_t) < 1.0:
        return
    near = far + frac * (user_t - far)  # same direction, strictly closer
    snr_far = uplink_rates(far, user_t, 100.0, MEAN).sinr
    snr_near = uplink_rates(near, user_t, 100.0, MEAN).sinr
    assert float(snr_near) > float(snr_far)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 4), st.integers(1, 30), st.integers(1, 16), st.integers(0, 2**31))
def test_batched_equals_one_at_a_time(n, k, batch, seed):
    g = torch.Generator().manual_seed(seed)
    uavs = torch.rand(batch, n, 2, generator=g, dtype=torch.float64) * 1000
    users = torch.rand(k, 2, generator=g, dtype=torch.float64) * 1000
    fading = torch.empty(batch, n, k, dtype=torch.float64).exponential_(generator=g)
    together = uplink_rates(uavs, users, 100.0, ChannelConfig(), fading).rate_bps
    alone = torch.stack([uplink_rates(uavs[b], users, 100.0, ChannelConfig(), fading[b]).rate_bps for b in range(batch)])
    torch.testing.assert_close(together, alone)


@settings(max_examples=60, deadline=None)
@given(geometry, st.integers(0, 2**31))
def test_interference_readings_are_ordered_all_ge_inter_cell_ge_co_channel(geom, seed):
    # the literal sum includes every other-cell user and the cell's own; co_channel
    # keeps one (mean) user per other cell: I_all >= I_inter_cell >= I_co_channel,
    # so rates go the other way. Association does not depend on the reading.
    uavs, users = (torch.tensor(x, dtype=torch.float64) for x in geom)
    fading = torch.empty(len(uavs), len(users), dtype=torch.float64).exponential_(generator=torch.Generator().manual_seed(seed))
    up = {m: uplink_rates(uavs, users, 100.0, ChannelConfig(interference=m), fading) for m in ("all", "inter_cell", "co_channel")}
    tol = 1 + 1e-9
    assert torch.equal(up["all"].serving, up["co_channel"].serving)
    assert (up["all"].interference_w * tol >= up["inter_cell"].interference_w).all()
    assert (up["inter_cell"].interference_w * tol >= up["co_channel"].interference_w).all()
    assert (up["all"].rate_bps <= up["inter_cell"].rate_bps * tol).all()
    assert (up["inter_cell"].rate_bps <= up["co_channel"].rate_bps * tol).all()
    if len(uavs) == 1:  # one cell: nothing from other cells under either reading
        for m in ("co_channel", "inter_cell"):  # up to the round-off of a subtraction
            assert (up[m].interference_w <= 1e-9 * up[m].sinr * dbm_to_watt(-90.0)).all()


def test_co_channel_two_uav_four_user_by_hand():
    # UAV 0 at (0,0) serves users 0, 1, 2; UAV 1 at (1000,0) serves user 3.
    uavs = torch.tensor([[0.0, 0.0], [1000.0, 0.0]], dtype=torch.float64)
    users = torch.tensor([[0.0, 0.0], [100.0, 0.0], [200.0, 50.0], [1000.0, 0.0]], dtype=torch.float64)
    up = uplink_rates(uavs, users, 100.0, ChannelConfig(fading="none", interference="co_channel"))
    dist = [[math.hypot(x - ux, y - uy) for (x, y) in users.tolist()] for (ux, uy) in uavs.tolist()]
    gain = [[10 ** (-_hand_loss_db(d) / 10) for d in row] for row in dist]
    serving = [0, 0, 0, 1]
    p = [10 ** ((min(20.0, -90 + 0.9 * (-10 * math.log10(gain[serving[k]][k])) + 20) - 30) / 10) for k in range(4)]
    noise = 10 ** ((-90 - 30) / 10)
    # cell 1 (one user) puts p3 g(0,3) into UAV 0; cell 0 (three users) puts the MEAN
    # of p_j g(1,j) over its users into UAV 1
    i_cell0 = p[3] * gain[0][3]
    i_cell1 = sum(p[j] * gain[1][j] for j in range(3)) / 3
    interference = [i_cell0, i_cell0, i_cell0, i_cell1]
    sinr = [p[k] * gain[serving[k]][k] / (noise + interference[k]) for k in range(4)]
    rate = [20e6 / 3 * math.log2(1 + s) for s in sinr[:3]] + [20e6 * math.log2(1 + sinr[3])]
    assert up.serving.tolist() == serving
    assert up.interference_w.tolist() == pytest.approx(interference, rel=1e-9)
    assert up.rate_bps.tolist() == pytest.approx(rate, rel=1e-9)
    # inter_cell would have summed cell 0's three users into UAV 1
    inter = uplink_rates(uavs, users, 100.0, ChannelConfig(fading="none", interference="inter_cell"))
    assert float(inter.interference_w[3]) == pytest.approx(3 * i_cell1, rel=1e-9)


def test_candidate_table_equals_free_positions():
    g = torch.Generator().manual_seed(0)
    cand = torch.rand(50, 2, generator=g, dtype=torch.float64) * 1000
    users = torch.rand(40, 2, generator=g, dtype=torch.float64) * 1000
    table = CandidateGainTable(cand, users, 100.0, MEAN)
    idx = torch.randint(50, (64, 3), generator=g)
    fading = torch.empty(64, 3, 40, dtype=torch.float64).exponential_(generator=g)
    fast = table.uplink(idx, fading=fading).rate_bps
    free = uplink_rates(cand[idx], users, 100.0, MEAN, fading).rate_bps
    torch.testing.assert_close(fast, free)
    assert table.loss_db.shape == (1, 50, 40)
    torch.testing.assert_close(table.loss_db[0], path_loss_db(cand, users, 100.0, MEAN))


def test_power_is_capped_at_p_max_for_a_far_user():
    # 3 km away the open-loop power P0 + 0.9 L + 20 dB is above 20 dBm: the cap binds
    uav = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    users = torch.tensor([[3000.0, 0.0], [10.0, 0.0]], dtype=torch.float64)
    up = uplink_rates(uav, users, 100.0, MEAN)
    open_loop_dbm = [-90 + 0.9 * _hand_loss_db(d) + 20 for d in (3000.0, 10.0)]
    assert open_loop_dbm[0] > 20 > open_loop_dbm[1]
    assert float(up.tx_power_w[0]) == pytest.approx(dbm_to_watt(20.0), rel=1e-12)
    assert float(up.tx_power_w[1]) == pytest.approx(dbm_to_watt(open_loop_dbm[1]), rel=1e-9)


def test_literal_interference_all_by_hand():
    # same geometry as the inter-cell case: now every other user interferes, own cell included
    uavs = torch.tensor([[0.0, 0.0], [1000.0, 0.0]], dtype=torch.float64)
    users = torch.tensor([[0.0, 0.0], [100.0, 0.0], [1000.0, 0.0]], dtype=torch.float64)
    up = uplink_rates(uavs, users, 100.0, ChannelConfig(fading="none", interference="all"))
    dist = [[0, 100, 1000], [1000, 900, 0]]
    gain = [[10 ** (-_hand_loss_db(x) / 10) for x in row] for row in dist]
    serving = [0, 0, 1]
    p = [dbm_to_watt(min(20.0, -90 + 0.9 * (-10 * math.log10(gain[serving[k]][k])) + 20)) for k in range(3)]
    expected = [sum(p[j] * gain[serving[k]][j] for j in range(3) if j != k) for k in range(3)]
    assert up.interference_w.tolist() == pytest.approx(expected, rel=1e-9)


def test_instantaneous_association_follows_the_faded_gain():
    # the user is nearer UAV 0, but a deep fade on that link hands it to UAV 1
    uavs = torch.tensor([[0.0, 0.0], [300.0, 0.0]], dtype=torch.float64)
    users = torch.tensor([[100.0, 0.0]], dtype=torch.float64)
    fading = torch.tensor([[0.01], [1.0]], dtype=torch.float64)
    average = uplink_rates(uavs, users, 100.0, ChannelConfig(association="average"), fading)
    instant = uplink_rates(uavs, users, 100.0, ChannelConfig(association="instantaneous"), fading)
    assert average.serving.tolist() == [0] and instant.serving.tolist() == [1]
    # power control still follows the serving link's mean loss
    assert float(instant.tx_power_w[0]) == pytest.approx(dbm_to_watt(min(20.0, -90 + 0.9 * _hand_loss_db(200.0) + 20)), rel=1e-9)


def test_first_argmax_is_the_first_of_equal_maxima_as_argmax_gives():
    """The association's argmax over UAVs, with ties (co-located UAVs, equal gains): the
    lowest index, as ``torch.argmax`` picks it, on 3-d and 4-d link tensors."""
    from rl_uav.physics.channel import first_argmax

    g = torch.Generator().manual_seed(0)
    for shape in [(7, 5, 300), (3, 4, 6, 200)]:
        x = 10.0 ** (-8.0 - 5.0 * torch.rand(shape, generator=g))  # gains of 80..130 dB
        x[..., 3, :] = x[..., 1, :]  # UAVs 1 and 3 co-located
        x[..., 0, ::4] = x[..., 2, ::4] = x.amax(-2)[..., ::4]  # and UAVs 0 and 2 tied at the top on every 4th user
        x[..., :, 1] = 1e-12  # every UAV equal on user 1
        top, first = first_argmax(x)
        expect = torch.argmax(x.transpose(-1, -2).contiguous(), dim=-1)  # innermost: argmax's first-index rule
        assert torch.equal(first, expect)
        assert torch.equal(top, x.amax(-2))
        assert bool((first[..., ::4] == 0).all()) and bool((first[..., 1] == 0).all())
