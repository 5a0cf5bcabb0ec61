"""Metrics against hand-computed cases and against nuscenes-devkit's own prediction metric functions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.metrics import ade, displacement, fde, min_ade, min_fde, miss_rate


def _case():
    """One sample, 3 steps along x, two modes: mode 0 offset 1 m in y, mode 1 exact but last step off by 3 m."""
    gt = torch.tensor([[[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]])                 # [1, 3, 2]
    m0 = gt[0] + torch.tensor([0.0, 1.0])                                      # errors 1, 1, 1
    m1 = gt[0].clone()
    m1[2] = torch.tensor([3.0, 3.0])                                           # errors 0, 0, 3
    pred = torch.stack([m0, m1])[None]                                         # [1, 2, 3, 2]
    return pred, gt, torch.ones(1, 3, dtype=torch.bool)


def test_displacement_and_per_mode_errors_by_hand():
    pred, gt, mask = _case()
    assert displacement(pred, gt, mask).tolist() == [[[1.0, 1.0, 1.0], [0.0, 0.0, 3.0]]]
    assert ade(pred, gt, mask).tolist() == [[1.0, 1.0]]
    assert fde(pred, gt, mask).tolist() == [[1.0, 3.0]]


def test_min_over_the_first_k_modes_by_hand():
    pred, gt, mask = _case()
    assert min_ade(pred, gt, mask, k=1).item() == 1.0
    assert min_fde(pred, gt, mask, k=1).item() == 1.0
    assert min_fde(pred, gt, mask, k=2).item() == 1.0
    assert min_fde(pred, gt, mask).item() == 1.0
    # make mode 1 better on average: ADE 2/3 < 1
    pred[0, 1, 2] = torch.tensor([3.0, 2.0])
    assert min_ade(pred, gt, mask, k=1).item() == 1.0
    assert min_ade(pred, gt, mask, k=2).item() == pytest.approx(2 / 3)
    assert min_ade(pred, gt, mask, k=10).item() == pytest.approx(2 / 3)   # k > K clips to K


def test_miss_rate_by_hand_and_threshold_edge():
    pred, gt, mask = _case()                      # max errors: mode 0 = 1 m, mode 1 = 3 m
    assert miss_rate(pred, gt, mask, k=1).tolist() == [False]
    assert miss_rate(pred, gt, mask, k=1, threshold_m=0.5).tolist() == [True]
    assert miss_rate(pred, gt, mask, k=2, threshold_m=0.5).tolist() == [True]
    assert miss_rate(pred, gt, mask, k=2, threshold_m=1.5).tolist() == [False]   # mode 0 hits
    pred[0, 1] = gt[0]                            # mode 1 now exact
    assert miss_rate(pred, gt, mask, k=1, threshold_m=1.0).tolist() == [True]    # devkit: >= misses
    assert miss_rate(pred, gt, mask, k=2, threshold_m=1.0).tolist() == [False]


def test_masked_steps_are_ignored_and_fde_uses_last_valid_step():
    pred, gt, mask = _case()
    mask[0, 2] = False                            # drop the step where mode 1 is 3 m off
    pred[0, 0, 2] = torch.tensor([100.0, 100.0])  # garbage at the masked step must not count
    assert ade(pred, gt, mask).tolist() == [[1.0, 0.0]]
    assert fde(pred, gt, mask).tolist() == [[1.0, 0.0]]
    assert miss_rate(pred, gt, mask, k=1, threshold_m=2.0).tolist() == [False]
    assert displacement(pred, gt, mask)[0, :, 2].tolist() == [0.0, 0.0]
    mask[0, 1] = False                            # a gap in the middle: last valid is step 0
    assert fde(pred, gt, mask).tolist() == [[1.0, 0.0]]


def test_sample_without_valid_future_is_nan_and_never_misses():
    pred, gt, _ = _case()
    mask = torch.zeros(1, 3, dtype=torch.bool)
    assert math.isnan(min_ade(pred, gt, mask).item())
    assert math.isnan(min_fde(pred, gt, mask).item())
    assert miss_rate(pred, gt, mask).tolist() == [False]


def test_bad_k_is_refused():
    pred, gt, mask = _case()
    with pytest.raises(ValueError):
        min_ade(pred, gt, mask, k=0)


def _devkit():
    return pytest.importorskip("nuscenes.eval.prediction.metrics")


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k_modes=st.integers(1, 6), t=st.integers(1, 12),
       k=st.integers(1, 6), scale=st.floats(0.1, 5.0))
def test_agrees_with_nuscenes_devkit(seed, k_modes, t, k, scale):
    """Same arrays through the devkit's min_ade_k / min_fde_k / miss_rate_top_k (which sort by probability)."""
    dk = _devkit()
    rng = np.random.default_rng(seed)
    gt = rng.normal(0, 3, (t, 2))
    pred = gt + rng.normal(0, scale, (k_modes, t, 2))
    probs = rng.dirichlet(np.ones(k_modes))
    order = np.argsort(-probs, kind="stable")
    stacked_gt = dk.stack_ground_truth(gt, k_modes)
    kk = min(k, k_modes)
    want_ade = dk.min_ade_k(pred, stacked_gt, probs)[0, kk - 1]
    want_fde = dk.min_fde_k(pred, stacked_gt, probs)[0, kk - 1]
    want_mr = dk.miss_rate_top_k(pred, stacked_gt, probs, 2.0)[0, kk - 1]
    p = torch.as_tensor(pred[order])[None]                    # ours: modes sorted, most likely first
    g, m = torch.as_tensor(gt)[None], torch.ones(1, t, dtype=torch.bool)
    assert min_ade(p, g, m, k=k).item() == pytest.approx(want_ade, rel=1e-9, abs=1e-12)
    assert min_fde(p, g, m, k=k).item() == pytest.approx(want_fde, rel=1e-9, abs=1e-12)
    assert bool(miss_rate(p, g, m, k=k).item()) == bool(want_mr)


def test_batched_equals_devkit_per_sample():
    """A batch of 50 samples x 10 modes at once equals the devkit called sample by sample."""
    dk = _devkit()
    rng = np.random.default_rng(7)
    s, k_modes, t = 50, 10, 12
    gt = rng.normal(0, 3, (s, t, 2))
    pred = gt[:, None] + rng.normal(0, 2.0, (s, k_modes, t, 2))
    probs = np.sort(rng.dirichlet(np.ones(k_modes), s), axis=1)[:, ::-1].copy()
    p, g, m = torch.as_tensor(pred), torch.as_tensor(gt), torch.ones(s, t, dtype=torch.bool)
    for k in (1, 5, 10):
        want = np.array([[dk.min_ade_k(pred[i], dk.stack_ground_truth(gt[i], k_modes), probs[i])[0, k - 1],
                          dk.min_fde_k(pred[i], dk.stack_ground_truth(gt[i], k_modes), probs[i])[0, k - 1],
                          dk.miss_rate_top_k(pred[i], dk.stack_ground_truth(gt[i], k_modes), probs[i], 2.0)[0, k - 1]]
                         for i in range(s)])
        np.testing.assert_allclose(min_ade(p, g, m, k).numpy(), want[:, 0], rtol=1e-9)
        np.testing.assert_allclose(min_fde(p, g, m, k).numpy(), want[:, 1], rtol=1e-9)
        np.testing.assert_array_equal(miss_rate(p, g, m, k).numpy(), want[:, 2].astype(bool))


def _random_case(rng, s, k_modes, t, p_valid):
    """pred [s, k_modes, t, 2] scattered around gt [s, t, 2], mask [s, t] True with probability p_valid."""
    gt = torch.as_tensor(rng.normal(0, 3, (s, t, 2)))
    pred = gt[:, None] + torch.as_tensor(rng.normal(0, 1.5, (s, k_modes, t, 2)))
    return pred, gt, torch.as_tensor(rng.random((s, t)) < p_valid)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_properties_monotone_in_k_and_invariant_to_rigid_motion(seed):
    rng = np.random.default_rng(seed)
    k_modes = 6
    pred, gt, mask = _random_case(rng, 5, k_modes, 8, 0.8)
    mask[:, 0] = True
    prev = None
    for k in range(1, k_modes + 1):
        cur = (min_ade(pred, gt, mask, k), min_fde(pred, gt, mask, k), miss_rate(pred, gt, mask, k))
        if prev is not None:
            assert (cur[0] <= prev[0]).all() and (cur[1] <= prev[1]).all() and (cur[2] <= prev[2]).all()
        prev = cur
    a = rng.uniform(-np.pi, np.pi)
    rot = torch.tensor([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    shift = torch.as_tensor(rng.normal(0, 10, 2))
    torch.testing.assert_close(min_ade(pred @ rot.T + shift, gt @ rot.T + shift, mask), min_ade(pred, gt, mask))
    torch.testing.assert_close(min_fde(pred @ rot.T + shift, gt @ rot.T + shift, mask), min_fde(pred, gt, mask))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_mode_errors_one_pass_equals_the_definitions(seed):
    """The one-pass helper used by `amd evaluate` gives exactly min_ade / min_fde / miss_rate for every k."""
    from amdcli.metrics import mode_errors

    rng = np.random.default_rng(seed)
    k_modes = 5
    pred, gt, mask = _random_case(rng, 6, k_modes, 7, 0.7)
    mask[0] = False                                   # one sample without any valid step
    a, f, worst = mode_errors(pred, gt, mask)
    for k in range(1, k_modes + 1):
        torch.testing.assert_close(a[:, :k].amin(-1), min_ade(pred, gt, mask, k), equal_nan=True)
        torch.testing.assert_close(f[:, :k].amin(-1), min_fde(pred, gt, mask, k), equal_nan=True)
        assert torch.equal((worst[:, :k] >= 2.0).all(-1), miss_rate(pred, gt, mask, k))
