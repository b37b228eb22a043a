"""Seeded generators of SPEC §6."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evrp_eps.problem import Params
from evrp_eps.problem.generators import (
    BS_CONSUMPTIONS_KW, MAX_SEED, PRESETS, REAL_LIKE_BS_RADIUS_KM, REAL_LIKE_CENTER_KM,
    REAL_LIKE_CS_RING_KM, generate, generate_instance, parse_preset, preset_names,
)

SIZES = {  # preset -> (n_ev, n_bs, n_cs, horizon_h)
    "syn-ev6": (6, 50, 12, 12), "syn-ev12": (12, 50, 12, 12), "syn-ev12s": (12, 25, 12, 12),
    "syn-th-12": (12, 25, 12, 12), "syn-th-24": (12, 25, 12, 24), "syn-th-36": (12, 25, 12, 36),
    "syn-th-48": (12, 25, 12, 48), "syn-bs-75": (12, 75, 12, 12), "syn-bs-7": (12, 7, 12, 12),
    "syn-ev-18": (18, 50, 18, 12), "syn-ev-1": (1, 50, 1, 12),
    "real-like-ev6": (6, 33, 62, 12), "real-like-ev12": (12, 46, 117, 12),
}
_fixture_ok = settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("preset", sorted(SIZES))
def test_sizes_names_and_validity(preset):
    n_ev, n_bs, n_cs, horizon = SIZES[preset]
    data = generate(preset, 2, seed=7)
    for i, d in enumerate(data):
        assert (d.n_ev, d.n_bs, d.n_cs) == (n_ev, n_bs, n_cs)
        assert d.horizon_h == horizon and d.coordinates == "planar"
        assert d.name == f"{preset}/seed7/{i}"
        d.validate()
        assert d.bs_pos.dtype == np.float64


def test_every_listed_preset_works():
    assert set(PRESETS) <= set(preset_names())
    for preset in PRESETS:
        generate(preset, 1).pop().validate()


def test_determinism_and_prefix(assert_same):
    for preset in ("syn-ev12", "real-like-ev6"):
        a, b = generate(preset, 3, seed=11), generate(preset, 3, seed=11)
        for x, y in zip(a, b):
            assert_same(x, y)
        ten = generate(preset, 10, seed=11)
        for x, y in zip(ten[:3], a):
            assert_same(x, y)
        for x, y in zip(generate(preset, 4, seed=11, first=6), ten[6:]):
            assert_same(x, y)
    other = generate("syn-ev12", 1, seed=12)[0]
    assert not np.array_equal(other.bs_pos, generate("syn-ev12", 1, seed=11)[0].bs_pos)
    first, second = generate("syn-ev12", 2, seed=11)
    assert not np.array_equal(first.bs_pos, second.bs_pos)


@settings(_fixture_ok, max_examples=10)
@given(seed=st.integers(0, MAX_SEED), n=st.integers(1, 6), i=st.integers(0, 5))
def test_instance_depends_only_on_seed_and_index(seed, n, i, assert_same):
    if i < n:
        assert_same(generate("syn-ev-4", n, seed)[i], generate_instance("syn-ev-4", seed, i))


def test_syn_th_share_data_across_horizons(assert_same):
    t12, t24 = generate("syn-th-12", 3, seed=5), generate("syn-th-24", 3, seed=5)
    for a, b in zip(t12, t24):
        assert a.horizon_h == 12 and b.horizon_h == 24
        assert_same(a.with_horizon(24).replace(name=b.name), b)
    assert generate("syn-th-24", 1, horizon_h=6)[0].horizon_h == 6
    assert generate("syn-ev6", 1, horizon_h=24)[0].horizon_h == 24


def test_bs_distribution():
    data = generate("syn-bs-100", 20, seed=1)  # 2000 BSs
    cap = np.concatenate([d.bs_capacity_kwh for d in data])
    cons = np.concatenate([d.bs_consumption_kw for d in data])
    init = np.concatenate([d.bs_initial_kwh for d in data])
    assert cap.size == 2000
    for value, weight in zip((2.34, 11.7, 35.1, 46.8), (6, 9, 51, 59)):
        assert abs(np.mean(cap == value) - weight / 125) < 0.03, value
    assert set(np.unique(cap)) == {2.34, 11.7, 35.1, 46.8}
    assert set(cons[cap == 2.34]) == {0.6, 0.7}
    assert set(cons[cap == 11.7]) == {1.1, 1.5, 1.7}
    big = cons[cap >= 35.1]
    allowed = set(np.round(np.arange(11, 60) / 10, 1).tolist())
    assert set(big.tolist()) == allowed and len(allowed) == 49
    assert np.array_equal(BS_CONSUMPTIONS_KW[2], np.round(np.arange(11, 60) / 10, 1))
    assert abs(big.mean() - 3.5) < 0.15
    frac = init / (0.8 * cap)
    assert frac.min() >= 0.5 and frac.max() < 1.0 + 1e-12 and abs(frac.mean() - 0.75) < 0.02
    pos = np.concatenate([d.bs_pos for d in data])
    assert pos.min() >= 0 and pos.max() <= 100 and abs(pos.mean() - 50) < 3


def test_cs_rates_and_ev_defaults():
    fast_share = []
    for preset in ("syn-ev-1", "syn-ev-2", "syn-ev-3", "syn-ev6", "real-like-ev6"):
        for d in generate(preset, 60, seed=3):
            assert set(np.unique(d.cs_rate_kw)) <= {3.0, 50.0}
            assert np.count_nonzero(d.cs_rate_kw == 50.0) >= max(1, d.n_cs // 2)
            assert d.cs_chargers.tolist() == [1] * d.n_cs
            fast_share.append(np.mean(d.cs_rate_kw == 50.0))
            assert np.all(d.ev_capacity_kwh == 60) and np.all(d.ev_initial_kwh == 48)
            assert np.all(d.ev_consumption_kwh_per_km == 0.161) and np.all(d.ev_discharge_kw == 10)
            assert np.all((d.ev_start_cs >= 0) & (d.ev_start_cs < d.n_cs))
            assert d.params == Params()
    assert 0.78 < np.mean(fast_share) < 0.9
    starts = np.concatenate([d.ev_start_cs for d in generate("syn-ev12", 100, seed=4)])
    counts = np.bincount(starts, minlength=12)
    assert counts.min() > 60 and counts.max() < 140  # uniform: 100 each


def test_forced_fast_rule_only_when_needed():
    # With 12 CSs, P(fewer than 6 fast) is ~0.4 %: most instances keep their draws.
    data = generate("syn-ev12", 300, seed=8)
    n_fast = np.array([np.count_nonzero(d.cs_rate_kw == 50) for d in data])
    assert n_fast.min() >= 6 and np.mean(n_fast) > 9


def test_real_like_geometry():
    cx, cy = REAL_LIKE_CENTER_KM
    for d in generate("real-like-ev12", 5, seed=2):
        r_bs = np.hypot(d.bs_pos[:, 0] - cx, d.bs_pos[:, 1] - cy)
        r_cs = np.hypot(d.cs_pos[:, 0] - cx, d.cs_pos[:, 1] - cy)
        assert r_bs.max() <= REAL_LIKE_BS_RADIUS_KM
        assert REAL_LIKE_CS_RING_KM[0] <= r_cs.min() and r_cs.max() <= REAL_LIKE_CS_RING_KM[1]
        assert np.array_equal(d.bs_initial_kwh, 0.8 * d.bs_capacity_kwh)
        assert d.distance_km.max() <= 9.0
    assert 40 < np.pi * REAL_LIKE_CS_RING_KM[1] ** 2 < 70  # km^2, like the paper's 46-66


def test_overrides():
    d = generate("syn-ev6", 1, chargers=3, alpha=50, gamma=0.5)[0]
    assert d.cs_chargers.tolist() == [3] * 12
    assert d.params.alpha == 50 and d.params.gamma == 0.5
    assert np.all(d.bs_initial_kwh < 0.5 * d.bs_capacity_kwh + 1e-12)
    same = generate("syn-ev6", 1)[0]
    assert np.array_equal(d.bs_pos, same.bs_pos)  # same draws, other parameters
    with pytest.raises(ValueError, match="unknown override 'colour'"):
        generate("syn-ev6", 1, colour="red")


@pytest.mark.parametrize("seed", [-1, 1.5, True, "7"])
def test_regression_a_bad_seed_is_named(seed):
    """numpy's own message ("SeedSequence expects int...") did not name the seed."""
    with pytest.raises(ValueError, match=f"generate: seed = {seed!r} must be an integer >= 0"):
        generate("syn-ev6", 1, seed=seed)


def test_regression_a_seed_above_the_largest_is_refused_as_on_the_command_line():
    """Python generated from seed 2**32 while the CLI and datasets refused it."""
    generate("syn-ev6", 1, seed=MAX_SEED)
    with pytest.raises(ValueError, match=f"generate: seed = {MAX_SEED + 1} must lie in"):
        generate("syn-ev6", 1, seed=MAX_SEED + 1)


@pytest.mark.parametrize("n", [-1, 2.0, True, "2"])
def test_regression_a_bad_count_is_named(n):
    # "'<' not supported between instances of 'str' and 'int'", or numpy's words
    with pytest.raises(ValueError, match=f"generate: n = {n!r} must be an integer >= 0"):
        generate("syn-ev6", n)


def test_regression_chargers_of_the_wrong_length_are_named():
    # numpy's "operands could not be broadcast together" named neither field nor CSs
    with pytest.raises(ValueError, match=r"generate: chargers = \[1, 2\] must be one count "
                                         r"for every CS or one per CS \(12\)"):
        generate("syn-ev6", 1, chargers=[1, 2])
    d = generate("syn-ev6", 1)[0]
    with pytest.raises(ValueError, match=r"with_chargers: chargers = \[1, 2\] must be"):
        d.with_chargers([1, 2])
    assert d.with_chargers(list(range(1, 13))).cs_chargers.tolist() == list(range(1, 13))


def test_unknown_presets():
    for bad in ("syn-ev7", "syn-bs-0", "real-ev6", "syn-th-x", ""):
        with pytest.raises(ValueError, match="valid presets: syn-ev6"):
            parse_preset(bad)
    assert parse_preset("Syn-Ev12S").name == "syn-ev12s"
    assert parse_preset("syn-bs-025").name == "syn-bs-25"
    with pytest.raises(ValueError):
        generate("syn-ev6", -1)


def test_any_size_pattern_gives_n_bs_m_evs_and_m_css():
    from evrp_eps.problem.generators import parse_preset

    spec = parse_preset("SYN-BS300-EV20")
    assert (spec.name, spec.n_bs, spec.n_ev, spec.n_cs) == ("syn-bs300-ev20", 300, 20, 20)
    d = generate("syn-bs30-ev4", 1, seed=0)[0]
    assert (d.n_bs, d.n_ev, d.n_cs) == (30, 4, 4)
    with pytest.raises(ValueError, match="unknown preset"):
        parse_preset("syn-bs0-ev3")


def test_distances_in_blocks_are_those_of_the_whole_matrix(monkeypatch):
    """Regression for memory: the matrices are filled in blocks of rows (no (n, n, 2)
    temporaries); the values are bit for bit those of the one-shot formula."""
    from evrp_eps.problem import distances as D

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 300, (37, 2))
    whole = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(axis=-1))
    monkeypatch.setattr(D, "BLOCK_ELEMENTS", 100)  # blocks of 2 rows, a short last one
    assert np.array_equal(D.euclidean_km(pts), whole)
    ll = np.column_stack([rng.uniform(34, 36, 37), rng.uniform(135, 137, 37)])
    blocked = D.haversine_km(ll)
    monkeypatch.setattr(D, "BLOCK_ELEMENTS", 10**9)
    assert np.array_equal(blocked, D.haversine_km(ll))
