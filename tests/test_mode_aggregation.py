"""predict/mode_aggregation.py: k-means merging of pooled modes against hand-computed cases, its invariants,
and `amd predict --aggregate` (refusals, what the predictions record)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.predict.mode_aggregation import aggregate_modes
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.predictions_io import load_predictions

from test_mode_ranking import _constant_paths
from test_predict_amd import CFG, _checkpoint



def _recipe(predictor, ranking: str, mirror: bool, aggregate: bool):
    """The predictor's recipe with these views and ranking."""
    return predictor.recipe.with_settings(ranking=ranking, mirror=mirror, aggregate=aggregate)

def _const(values, steps=3):
    """Scales (or anything per mode) constant over steps and axes: [1, K, T, 2]."""
    return torch.tensor(values, dtype=torch.float64)[None, :, None, None].expand(1, len(values), steps, 2).clone()


def test_hand_computed_two_clusters():
    # modes at x = 0, 1, 10, 12 (p .1 .3 .2 .4), centres started at 0 and 10: {0, 1} and {10, 12} ->
    # x = (0 * .1 + 1 * .3) / .4 = .75 and (10 * .2 + 12 * .4) / .6 = 11.333; the next step keeps them.
    # Scales 1, 3, 5, 7 -> (.1 + .9) / .4 = 2.5 and (1 + 2.8) / .6 = 6.333.
    prob = torch.tensor([[0.1, 0.3, 0.2, 0.4]], dtype=torch.float64)
    p, loc, scale = aggregate_modes(prob, _constant_paths([0, 1, 10, 12]), _const([1, 3, 5, 7]),
                                    _constant_paths([0, 10]), _const([9, 9]))
    np.testing.assert_allclose(p.numpy(), [[0.4, 0.6]], atol=1e-12)
    np.testing.assert_allclose(loc[0, :, :, 0].numpy(), [[0.75] * 3, [34 / 3] * 3], atol=1e-12)
    assert (loc[..., 1] == 0).all()
    np.testing.assert_allclose(scale[0, :, 0, 0].numpy(), [2.5, 3.8 / 0.6], atol=1e-12)


def test_a_centre_no_mode_joins_keeps_its_place_and_scale_at_probability_zero():
    prob = torch.tensor([[0.5, 0.5]], dtype=torch.float64)
    p, loc, scale = aggregate_modes(prob, _constant_paths([0, 1]), _const([1, 1]),
                                    _constant_paths([0, 100, 0.9]), _const([2, 3, 4]))
    np.testing.assert_allclose(p.numpy(), [[0.5, 0.0, 0.5]], atol=1e-12)
    np.testing.assert_allclose(loc[0, :, 0, 0].numpy(), [0, 100, 1], atol=1e-12)
    np.testing.assert_allclose(scale[0, :, 0, 0].numpy(), [1, 3, 1], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(b=st.integers(1, 4), k=st.integers(1, 6), seed=st.integers(0, 10_000))
def test_two_identical_views_give_back_the_own_modes(b, k, seed):
    g = torch.Generator().manual_seed(seed)
    prob = torch.softmax(torch.randn(b, k, generator=g, dtype=torch.float64), -1)         # [B, K]
    loc = torch.randn(b, k, 4, 2, generator=g, dtype=torch.float64) * 5                  # [B, K, T, 2]
    scale = torch.rand(b, k, 4, 2, generator=g, dtype=torch.float64) + 0.1
    p, out, sc = aggregate_modes(torch.cat([prob, prob], 1) / 2, torch.cat([loc, loc], 1),
                                 torch.cat([scale, scale], 1), loc, scale)
    np.testing.assert_allclose(p.numpy(), prob.numpy(), atol=1e-12)
    np.testing.assert_allclose(out.numpy(), loc.numpy(), atol=1e-12)
    np.testing.assert_allclose(sc.numpy(), scale.numpy(), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(b=st.integers(1, 4), k=st.integers(1, 6), seed=st.integers(0, 10_000))
def test_centres_are_a_distribution_over_weighted_means_of_the_mixture(b, k, seed):
    g = torch.Generator().manual_seed(seed)
    mix_prob = torch.softmax(torch.randn(b, 2 * k, generator=g, dtype=torch.float64), -1)
    mix_loc = torch.randn(b, 2 * k, 4, 2, generator=g, dtype=torch.float64)
    mix_scale = torch.rand(b, 2 * k, 4, 2, generator=g, dtype=torch.float64) + 0.1
    p, loc, scale = aggregate_modes(mix_prob, mix_loc, mix_scale, mix_loc[:, :k], mix_scale[:, :k])
    assert p.shape == (b, k) and loc.shape == scale.shape == (b, k, 4, 2)
    np.testing.assert_allclose(p.sum(1).numpy(), 1.0, atol=1e-12)
    assert (p >= 0).all()
    lo, hi = mix_loc.amin(1, keepdim=True), mix_loc.amax(1, keepdim=True)           # convex combinations
    assert ((loc >= lo - 1e-9) & (loc <= hi + 1e-9)).all()
    assert ((scale >= mix_scale.amin(1, keepdim=True) - 1e-9) & (scale <= mix_scale.amax(1, keepdim=True) + 1e-9)).all()


def _lloyd_whole_batch(mix_prob, mix_loc, mix_scale, init_loc, init_scale, iterations=10):
    """Lloyd's steps over every sample until no sample's assignment changes (the code before samples that
    settled were left out of later steps)."""
    k = init_loc.shape[1]
    loc, nearest = init_loc, None
    for _ in range(iterations):
        dist = torch.linalg.vector_norm(mix_loc[:, :, None] - loc[:, None], dim=-1).mean(-1)
        if nearest is not None and torch.equal(dist.argmin(2), nearest):
            break
        nearest = dist.argmin(2)
        member = torch.nn.functional.one_hot(nearest, k).to(mix_prob.dtype) * mix_prob[..., None]
        mass = member.sum(1)
        moved = torch.einsum("bjk,bjtd->bktd", member, mix_loc) / mass.clamp_min(1e-300)[:, :, None, None]
        loc = torch.where(mass[:, :, None, None] > 0, moved, loc)
    scale = torch.einsum("bjk,bjtd->bktd", member, mix_scale) / mass.clamp_min(1e-300)[:, :, None, None]
    return mass / mass.sum(1, keepdim=True), loc, torch.where(mass[:, :, None, None] > 0, scale, init_scale)


@settings(max_examples=30, deadline=None)
@given(b=st.integers(1, 12), k=st.integers(1, 6), iterations=st.integers(1, 10), seed=st.integers(0, 10_000))
def test_leaving_settled_samples_out_changes_no_bit(b, k, iterations, seed):
    g = torch.Generator().manual_seed(seed)
    mix_prob = torch.softmax(torch.randn(b, 3 * k, generator=g, dtype=torch.float64), -1)
    mix_loc = torch.randn(b, 3 * k, 4, 2, generator=g, dtype=torch.float64) * 5
    mix_scale = torch.rand(b, 3 * k, 4, 2, generator=g, dtype=torch.float64) + 0.1
    args = (mix_prob, mix_loc, mix_scale, mix_loc[:, :k], mix_scale[:, :k], iterations)
    for got, want in zip(aggregate_modes(*args), _lloyd_whole_batch(*args)):
        assert torch.equal(got, want)


def test_aggregated_prediction_ranks_k_modes(tmp_path):
    from amdcli.data.samples import SampleSet

    samples = SampleSet.from_part(write_synthetic_root(tmp_path / "data", {"test": 8}, lanes=True) / "test")
    _checkpoint(tmp_path / "best.pt")
    predictor = AMDPredictor(tmp_path / "best.pt")
    merged = predictor.predict(samples, _recipe(predictor, "coverage", True, True), show_progress=False)
    plain = predictor.predict(samples, _recipe(predictor, "coverage", True, False), show_progress=False)
    assert merged.loc.shape == merged.scale.shape == (8, CFG.num_modes, 12, 2)
    np.testing.assert_allclose(merged.prob.sum(1), 1.0, atol=1e-12)
    np.testing.assert_allclose(merged.model_prob.sum(1), 1.0, atol=1e-12)
    assert (np.diff(merged.prob, axis=1) <= 1e-12).all()
    assert not np.allclose(merged.loc, plain.loc)                  # the mirrored modes moved the centres
    with pytest.raises(ValueError, match="needs the mirrored prediction"):
        predictor.predict(samples, _recipe(predictor, "coverage", False, True), show_progress=False)


def test_predict_aggregates_only_when_asked_and_refuses_it_without_the_mirror(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 5}, lanes=True) / "test"
    _checkpoint(tmp_path / "plain.pt")
    cases = (([], False), (["--mirror", "on"], False), (["--mirror", "on", "--aggregate", "on"], True),
             (["--mirror", "on", "--aggregate", "auto"], False))      # a run's checkpoint records no choice
    for n, (option, expected) in enumerate(cases):
        out = tmp_path / f"{n}.parquet"
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "plain.pt"),
                                       "--out", str(out), *option])
        assert res.exit_code == 0, res.output
        assert load_predictions(out).meta["aggregate"] is expected, option
    for option, message in ((["--aggregate", "sideways"], "unknown aggregate 'sideways'"),
                            (["--aggregate", "on"], "needs the mirrored prediction"),
                            (["--mirror", "off", "--aggregate", "on"], "needs the mirrored prediction")):
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "plain.pt"), "--out",
                                       str(tmp_path / "x.parquet"), *option])
        assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "x.parquet").exists()
