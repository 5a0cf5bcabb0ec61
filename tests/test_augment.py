"""Trajectory augmentations (TA), random rotation, mirror and scale: hand cases and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import assume, given, settings, strategies as st

from amdcli.augment.trajectory_augmentation import (augment_trajectories, choose_augmentations, mask_points,
                                                    random_mirror, random_rotation, random_scale, shift,
                                                    simplify, subset)
from amdcli.data.frames import to_global_torch
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.config import AugmentConfig


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _rdp_reference(points: list[tuple[float, float]], eps: float) -> list[int]:
    """Textbook recursive Ramer-Douglas-Peucker (point-to-segment distance) -> kept positions."""
    def dist(p, a, c):
        ax, ay = c[0] - a[0], c[1] - a[1]
        den = ax * ax + ay * ay
        t = 0.0 if den < 1e-12 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / den))
        return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)

    def rec(lo, hi):
        if hi - lo < 2:
            return []
        d = [dist(points[i], points[lo], points[hi]) for i in range(lo + 1, hi)]
        j = int(np.argmax(d))
        assume(abs(d[j] - eps) >= 1e-9)   # within rounding of eps, which side it falls is no answer
        if d[j] <= eps:
            return []
        m = lo + 1 + j
        return rec(lo, m) + [m] + rec(m, hi)

    return [0] + rec(0, len(points) - 1) + [len(points) - 1] if len(points) > 1 else list(range(len(points)))


def test_simplify_known_polyline():
    # an L shape with small wiggles: only the corner and the ends carry the shape
    xy = torch.tensor([[[0, 0], [1, 0.02], [2, -0.03], [3, 0], [3, 1], [3.04, 2], [3, 3]]], dtype=torch.float32)
    mask = torch.ones(1, 7, dtype=torch.bool)
    assert simplify(xy, mask, 0.1)[0].tolist() == [True, False, False, True, False, False, True]
    # eps 0.025: (2, -0.03) is 0.03 off (0,0)-(3,0), then (1, 0.02) is 0.035 off (0,0)-(2,-0.03);
    # (3.04, 2) is 0.04 off (3,0)-(3,3), then (3, 1) only 0.02 off (3,0)-(3.04,2)
    assert simplify(xy, mask, 0.025)[0].tolist() == [True, True, True, True, False, True, True]
    # invalid points are never kept, the ends are the first and last *valid* ones
    mask2 = torch.tensor([[False, True, True, True, True, True, False]])
    kept = simplify(xy, mask2, 0.1)[0].tolist()
    assert kept[0] is False and kept[6] is False and kept[1] and kept[5]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=12), st.floats(0.01, 2.0))
def test_simplify_matches_recursive_reference(points, eps):
    xy = torch.tensor([points], dtype=torch.float64)
    mask = torch.ones(1, len(points), dtype=torch.bool)
    kept = torch.nonzero(simplify(xy, mask, eps)[0]).flatten().tolist()
    assert kept == _rdp_reference(points, eps)


def test_shift_magnitude_and_masked_points():
    xy = torch.zeros(2000, 8, 2)
    mask = torch.ones(2000, 8, dtype=torch.bool)
    mask[:, :2] = False
    out = shift(xy, mask, 0.1, _gen())
    assert torch.all(out[:, :2] == 0)                        # masked points stay at 0
    offsets = out[:, 2:]
    assert offsets.std().item() == pytest.approx(0.1, rel=0.05)
    assert offsets.mean().abs().item() < 0.01


def test_mask_points_count_and_last_kept():
    mask = torch.ones(50, 8, dtype=torch.bool)
    mask[:25, :3] = False                                     # 5 valid points
    out = mask_points(mask, 0.3, _gen())
    assert (out[25:].sum(1) == 8 - 2).all()                   # floor(0.3 * 8) = 2 dropped
    assert (out[:25].sum(1) == 5 - 1).all()                   # floor(0.3 * 5) = 1 dropped
    assert out[:, -1].all()                                   # never the last observed point
    assert not (out & ~mask).any()
    two = torch.tensor([[False] * 6 + [True, True]])
    assert mask_points(two, 0.9, _gen())[0].sum() == 2       # at least two stay


def test_subset_is_contiguous_window():
    mask = torch.ones(200, 8, dtype=torch.bool)
    mask[100:, :2] = False                                    # 6 valid
    out = subset(mask, 0.7, _gen())
    assert (out[:100].sum(1) == 6).all()                      # ceil(0.7 * 8) = 6
    assert (out[100:].sum(1) == 5).all()                      # ceil(0.7 * 6) = 5
    for row in out:
        idx = torch.nonzero(row).flatten()
        assert (idx[1:] - idx[:-1] == 1).all()                # contiguous
    starts = {int(torch.nonzero(r).flatten()[0]) for r in out[:100]}
    assert starts == {0, 1, 2}                                # every start drawn


def test_choose_augmentations_non_empty_and_seeded():
    a = choose_augmentations(500, 0.3, _gen(3))
    assert a.shape == (500, 4) and a.any(1).all()
    assert torch.equal(a, choose_augmentations(500, 0.3, _gen(3)))
    assert 0.2 < a.float().mean().item() < 0.6


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 6), st.integers(2, 20))
def test_augment_properties(seed, batch, steps):
    g = torch.Generator().manual_seed(seed)
    xy = torch.randn(batch, steps, 2, generator=g)
    mask = torch.rand(batch, steps, generator=g) > 0.3
    mask[:, -1] = True
    xy = torch.where(mask[..., None], xy, torch.zeros_like(xy))
    out, m, applied = augment_trajectories(xy, mask, AugmentConfig(), g)
    assert out.shape == xy.shape and m.shape == mask.shape and applied.shape == (batch, 4)
    assert not (m & ~mask).any()                              # only drops points, never invents them
    assert torch.all(out[~m] == 0)                            # dropped points are re-masked
    n_in, n_out = mask.sum(1), m.sum(1)
    assert torch.all(n_out >= torch.minimum(n_in, torch.tensor(2)))
    unshifted = ~applied[:, 1]
    assert torch.equal(out[unshifted][m[unshifted]], xy[unshifted][m[unshifted]])


def test_random_rotation_keeps_global_positions(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 8}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(8))
    rot = random_rotation(batch, _gen(), 180.0)
    for name in ("target_hist", "target_fut", "nbr_hist", "lane_nodes"):
        a, b = getattr(batch, name).double(), getattr(rot, name).double()
        shape = (-1,) + (1,) * (a.dim() - 2)
        ga = to_global_torch(a, batch.origin.view(*shape, 2), batch.rotation.view(shape))
        gb = to_global_torch(b, rot.origin.view(*shape, 2), rot.rotation.view(shape))
        torch.testing.assert_close(ga, gb, atol=1e-4, rtol=0)
        torch.testing.assert_close(a.norm(dim=-1), b.norm(dim=-1), atol=1e-4, rtol=0)  # about the origin
    assert not torch.allclose(batch.target_hist, rot.target_hist)
    assert torch.equal(batch.target_hist_mask, rot.target_hist_mask)


def test_random_mirror_reflects_whole_scenes_of_drawn_samples(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 16}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(16))
    names = ("target_hist", "target_fut", "nbr_hist", "lane_nodes")
    always = random_mirror(batch, _gen(), p=1.0)
    never = random_mirror(batch, _gen(), p=0.0)
    for name in names:
        a = getattr(batch, name)
        torch.testing.assert_close(getattr(always, name), a * torch.tensor([1.0, -1.0]), atol=0, rtol=0)
        assert torch.equal(getattr(never, name), a)
    # p = 1/2: each sample is either untouched or reflected in every tensor, and both happen
    half = random_mirror(batch, _gen(3), p=0.5)
    flipped = torch.tensor([torch.equal(half.target_fut[i], always.target_fut[i])
                           and not torch.equal(half.target_fut[i], batch.target_fut[i]) for i in range(16)])
    assert 0 < int(flipped.sum()) < 16
    for name in names:
        expected = torch.where(flipped.view((-1,) + (1,) * (getattr(batch, name).dim() - 1)),
                               getattr(always, name), getattr(batch, name))
        assert torch.equal(getattr(half, name), expected)
    assert torch.equal(half.lane_adj, batch.lane_adj) and torch.equal(half.target_hist_mask, batch.target_hist_mask)


def test_random_scale_scales_whole_scenes_by_one_factor_in_range(tmp_path):
    root = write_synthetic_root(tmp_path, {"train": 64}, lanes=True)
    batch = SampleSet.from_part(root / "train").batch(np.arange(64))
    out = random_scale(batch, _gen(), 0.5, 2.0)
    t = batch.target_fut_mask
    factor = out.target_fut[t].norm(dim=-1) / batch.target_fut[t].norm(dim=-1)      # every valid future point
    per_sample = (out.target_fut.norm(dim=-1).sum(1) / batch.target_fut.norm(dim=-1).sum(1))  # [B]
    assert bool(((per_sample >= 0.5 - 1e-5) & (per_sample <= 2.0 + 1e-5)).all())
    assert float(per_sample.min()) < 0.8 and float(per_sample.max()) > 1.25          # both ways, log-uniform
    torch.testing.assert_close(factor, per_sample[:, None].expand_as(t)[t], atol=1e-4, rtol=1e-4)
    for name in ("target_hist", "nbr_hist", "lane_nodes"):                         # the same factor everywhere
        a = getattr(batch, name)
        f = per_sample.view((-1,) + (1,) * (a.dim() - 1))
        torch.testing.assert_close(getattr(out, name), a * f, atol=1e-4, rtol=1e-4)
    assert torch.equal(out.origin, batch.origin) and torch.equal(out.rotation, batch.rotation)
    same = random_scale(batch, _gen(), 1.0, 1.0)
    torch.testing.assert_close(same.target_hist, batch.target_hist, atol=0, rtol=0)
