"""predict/mode_ranking.py: the coverage ranking against a hand-computed case, its invariants, and mirroring."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.synthetic import write_synthetic_root
from amdcli.predict.mode_ranking import coverage_ranking, first_modes, merge_mirrored, rank_modes
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.predictions_io import load_predictions

from test_predict_amd import CFG, _checkpoint


def _constant_paths(xs, steps=3):
    """Modes that sit still at x = xs (the ADE between two of them is |x_a - x_b|): [1, K, T, 2]."""
    loc = torch.zeros(1, len(xs), steps, 2, dtype=torch.float64)
    loc[0, :, :, 0] = torch.tensor(xs, dtype=torch.float64)[:, None]
    return loc


def test_hand_computed_three_modes():
    # D = [[0, 1, 10], [1, 0, 9], [10, 9, 0]], p = [.4, .4, .2]: expected ADE 2.4, 2.2, 7.6 -> mode 1 first;
    # then mode 2 leaves .4 * 1 = 0.4, mode 0 leaves .2 * 9 = 1.8 -> mode 2; gains (M = [10, 9, 10]):
    # .4*9 + .4*9 + .2*1 = 7.4, .2*9 = 1.8, .4*1 = 0.4, of sum p M = 9.6.
    order, weight = coverage_ranking(torch.tensor([[0.4, 0.4, 0.2]], dtype=torch.float64), _constant_paths([0, 1, 10]))
    assert order.tolist() == [[1, 2, 0]]
    np.testing.assert_allclose(weight.numpy(), [[7.4 / 9.6, 1.8 / 9.6, 0.4 / 9.6]], atol=1e-12)
    _, by_prob, _, model_prob = rank_modes("probability", torch.tensor([[0.2, 0.5, 0.3]], dtype=torch.float64),
                                           _constant_paths([0, 1, 2]), _constant_paths([0, 1, 2]))
    assert by_prob[0, :, 0, 0].tolist() == [1, 2, 0] and model_prob.tolist() == [[0.5, 0.3, 0.2]]


def test_identical_modes_keep_the_probability_order():
    prob = torch.tensor([[0.1, 0.6, 0.3]], dtype=torch.float64)
    order, weight = coverage_ranking(prob, _constant_paths([2, 2, 2]))
    assert order.tolist() == [[1, 2, 0]]
    np.testing.assert_allclose(weight.numpy(), [[0.6, 0.3, 0.1]])


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.integers(1, 8), st.integers(0, 10_000))
def test_weights_sort_the_order_and_the_first_minimises_expected_ade(b, k, seed):
    g = torch.Generator().manual_seed(seed)
    loc = torch.randn(b, k, 4, 2, generator=g, dtype=torch.float64) * 3
    prob = torch.softmax(torch.randn(b, k, generator=g, dtype=torch.float64), -1)
    weight, ranked, scale, model_prob = rank_modes("coverage", prob, loc, loc.abs())
    order = coverage_ranking(prob, loc)[0]
    assert sorted(order[0].tolist()) == list(range(k))                               # a permutation
    assert (weight.diff(dim=1) <= 1e-12).all() and (weight >= 0).all()               # submodular gains
    np.testing.assert_allclose(weight.sum(1).numpy(), 1.0, atol=1e-12)
    torch.testing.assert_close(model_prob, prob.gather(1, order))
    torch.testing.assert_close(ranked, loc.gather(1, order[:, :, None, None].expand_as(loc)))
    torch.testing.assert_close(scale, ranked.abs())
    dist = torch.linalg.vector_norm(loc[:, :, None] - loc[:, None], dim=-1).mean(-1)  # [B, K, K]
    risk = (dist * prob[:, None]).sum(-1)                                            # [B, K]
    torch.testing.assert_close(risk.gather(1, order[:, :1])[:, 0], risk.min(1).values)


def test_unknown_ranking_is_refused():
    with pytest.raises(ValueError, match="unknown ranking"):
        rank_modes("entropy", torch.ones(1, 1), torch.zeros(1, 1, 2, 2), torch.ones(1, 1, 2, 2))


def test_predict_writes_coverage_weights_and_the_model_probabilities(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 10}, lanes=True) / "test"
    _checkpoint(tmp_path / "best.pt")
    outs = {}
    for ranking in ("coverage", "probability"):
        outs[ranking] = tmp_path / f"{ranking}.parquet"
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"),
                                       "--out", str(outs[ranking]), "--ranking", ranking])
        assert res.exit_code == 0, res.output
    cov, by_prob = load_predictions(outs["coverage"]), load_predictions(outs["probability"])
    table = pq.read_table(outs["coverage"])
    assert "model_prob" in table.column_names and "model_prob" not in pq.read_schema(outs["probability"]).names
    assert cov.meta["ranking"] == "coverage" and (np.diff(cov.prob, axis=1) <= 1e-12).all()
    model_prob = table.column("model_prob").to_numpy().reshape(10, -1)
    # the same modes in another order: each coverage mode's model probability is that mode's in the other file
    for i in range(10):
        j = [int(np.argmin(np.abs(by_prob.local[i] - m).sum((1, 2)))) for m in cov.local[i]]
        assert sorted(j) == list(range(by_prob.num_modes))
        np.testing.assert_allclose(model_prob[i], by_prob.prob[i, j], atol=1e-9)
    res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"),
                                   "--out", str(tmp_path / "x.parquet"), "--ranking", "entropy"])
    assert res.exit_code == 2 and "unknown ranking 'entropy'" in res.output


def test_merge_mirrored_pools_both_views_at_half_weight_and_first_modes_renormalises():
    loc, loc_m = _constant_paths([0, 4]), _constant_paths([1, 9])
    prob, loc2, scale = merge_mirrored(torch.tensor([[0.6, 0.4]], dtype=torch.float64), loc, loc.abs() + 1,
                                       torch.tensor([[0.5, 0.5]], dtype=torch.float64), loc_m, loc_m.abs() + 2)
    np.testing.assert_allclose(prob.numpy(), [[0.3, 0.2, 0.25, 0.25]])
    assert loc2[0, :, 0, 0].tolist() == [0, 4, 1, 9] and scale[0, :, 0, 0].tolist() == [1, 5, 3, 11]
    # probability order of the four: 0.3 (x=0), 0.25 (x=1), 0.25 (x=9), 0.2 (x=4); the two first, renormalised
    weight, kept, _, model_prob = first_modes(rank_modes("probability", prob, loc2, scale), 2)
    assert kept[0, :, 0, 0].tolist() == [0, 1]
    np.testing.assert_allclose(weight.numpy(), [[0.3 / 0.55, 0.25 / 0.55]])
    np.testing.assert_allclose(model_prob.numpy(), weight.numpy())


def _mirrored(samples):
    """The same samples with every position reflected y -> -y (target frame)."""
    out = samples.subset(np.arange(len(samples)))
    for name in ("target_hist", "target_fut", "nbr_hist", "lane_nodes"):
        out.arrays[name] = out.arrays[name] * np.array([1, -1], dtype=out.arrays[name].dtype)
    return out


def test_mirrored_prediction_is_mirror_equivariant(tmp_path):
    """With mirroring, a scene and its mirror image get mirror-image forecasts: the pooled 2K modes are
    the same set reflected, and the coverage ranking depends only on distances and probabilities."""
    from amdcli.data.samples import SampleSet

    samples = SampleSet.from_part(write_synthetic_root(tmp_path / "data", {"test": 6}, lanes=True) / "test")
    _checkpoint(tmp_path / "best.pt")
    predictor = AMDPredictor(tmp_path / "best.pt")
    a = predictor.predict(samples, show_progress=False, ranking="coverage", mirror=True)
    b = predictor.predict(_mirrored(samples), show_progress=False, ranking="coverage", mirror=True)
    plain = predictor.predict(samples, show_progress=False, ranking="coverage")
    assert a.loc.shape == plain.loc.shape == (6, CFG.num_modes, 12, 2)
    np.testing.assert_allclose(b.loc, a.loc * np.array([1, -1]), atol=1e-6)
    np.testing.assert_allclose(b.prob, a.prob, atol=1e-9)
    np.testing.assert_allclose(a.prob.sum(1), 1.0, atol=1e-12)
    np.testing.assert_allclose(a.model_prob.sum(1), 1.0, atol=1e-12)
    assert not np.allclose(a.loc, plain.loc)


def test_predict_mirrors_by_default_only_a_model_trained_on_mirrored_scenes(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 5}, lanes=True) / "test"
    _checkpoint(tmp_path / "plain.pt")
    mirrored = tmp_path / "mirrored.pt"
    _checkpoint(mirrored)
    ck = torch.load(mirrored, weights_only=True)
    ck["config"]["contrastive"] = {"augment": {"random_mirror": True}}
    torch.save(ck, mirrored)
    for checkpoint, option, expected in (("plain.pt", [], False), ("mirrored.pt", [], True),
                                         ("mirrored.pt", ["--mirror", "off"], False),
                                         ("plain.pt", ["--mirror", "on"], True)):
        out = tmp_path / f"{checkpoint}-{len(option)}-{expected}.parquet"
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / checkpoint),
                                       "--out", str(out), *option])
        assert res.exit_code == 0, res.output
        assert load_predictions(out).meta["mirror"] is expected, (checkpoint, option)
    res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(mirrored), "--out",
                                   str(tmp_path / "x.parquet"), "--mirror", "sideways"])
    assert res.exit_code == 2 and "unknown mirror 'sideways'" in res.output
