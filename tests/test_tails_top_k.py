"""The Top k% rule: exact counts, the highest scores, a deterministic tie-break, NaN never in a tail."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.tails.top_k import rank_ascending, top_k_flags


def _ids(n: int) -> np.ndarray:
    return np.array([f"s{i:05d}" for i in range(n)], object)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 700), st.integers(0, 2**31 - 1), st.booleans())
def test_counts_are_floor_n_k_over_100_and_hold_the_highest(n, seed, ties):
    rng = np.random.default_rng(seed)
    score = rng.integers(0, 5, n).astype(float) if ties else rng.normal(size=n)
    flags = top_k_flags(score, _ids(n))
    for k, flag in flags.items():
        assert flag.sum() == (n * k) // 100
        if flag.any() and not flag.all():
            assert score[flag].min() >= score[~flag].max()
    for k in range(1, 5):
        assert not (flags[k] & ~flags[k + 1]).any()               # nested: Top 1% within Top 2% ...


def test_hand_case_two_hundred_samples():
    score = np.arange(200, dtype=float)[::-1]                    # sample 0 has the highest score
    flags = top_k_flags(score, _ids(200))
    assert np.flatnonzero(flags[1]).tolist() == [0, 1]
    assert np.flatnonzero(flags[5]).tolist() == list(range(10))
    assert flags[1].sum() == 2 and flags[3].sum() == 6


def test_ties_broken_by_sample_id_whatever_the_row_order():
    score = np.zeros(100)
    ids = _ids(100)
    flag = top_k_flags(score, ids, (2,))[2]
    assert sorted(ids[flag]) == ["s00098", "s00099"]              # equal scores: the last ids are in the tail
    perm = np.random.default_rng(1).permutation(100)
    flag_perm = top_k_flags(score[perm], ids[perm], (2,))[2]
    assert sorted(ids[perm][flag_perm]) == ["s00098", "s00099"]


def test_nan_scores_rank_first_and_eligibility_only_removes():
    score = np.r_[np.full(50, np.nan), np.arange(50.0)]
    rank = rank_ascending(score, _ids(100))
    assert (rank[:50] < 50).all()
    eligible = np.ones(100, bool)
    eligible[-1] = False
    flag = top_k_flags(score, _ids(100), (3,), eligible=eligible)[3]
    assert flag.sum() == 2 and not flag[-1] and flag[-3:-1].all()


def test_secondary_key_breaks_score_ties_before_sample_id():
    score = np.array([np.inf, np.inf, np.inf, 1.0] + [0.0] * 96)   # three overlapping samples tie at 1/TTC = inf
    depth = np.array([0.1, 0.5, 0.3, 0.0] + [0.0] * 96)             # ... the deepest overlap ranks riskiest
    flags = top_k_flags(score, _ids(100), (1, 2, 3), secondary=depth)
    assert np.flatnonzero(flags[1]).tolist() == [1]
    assert np.flatnonzero(flags[2]).tolist() == [1, 2]
    assert np.flatnonzero(flags[3]).tolist() == [0, 1, 2]
