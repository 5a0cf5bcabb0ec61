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
from amdcli.predict.mode_ranking import coverage_ranking, laplace_grid, miss_ranking, pooled_mixture, rank_modes
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.predictions_io import load_predictions

from test_predict_amd import CFG, _checkpoint



def _recipe(predictor, ranking: str, mirror: bool, aggregate: bool):
    """The predictor's recipe with these views and ranking."""
    return predictor.recipe.with_settings(ranking=ranking, mirror=mirror, aggregate=aggregate)

def _constant_paths(xs, steps=3):
    """Modes that sit still at x = xs (the ADE between two of them is |x_a - x_b|): [1, K, T, 2]."""
    loc = torch.zeros(1, len(xs), steps, 2, dtype=torch.float64)
    loc[0, :, :, 0] = torch.tensor(xs, dtype=torch.float64)[:, None]
    return loc


def _random_modes(b, k, seed):
    """Random probabilities [B, K] and paths [B, K, 4, 2] from a seed."""
    g = torch.Generator().manual_seed(seed)
    loc = torch.randn(b, k, 4, 2, generator=g, dtype=torch.float64) * 3
    return torch.softmax(torch.randn(b, k, generator=g, dtype=torch.float64), -1), loc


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
    prob, loc = _random_modes(b, k, seed)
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


def test_miss_ranking_hand_computed():
    # endpoints at x = 0, 3, 6, p = .46, .1, .44, scales 0 (every draw at its mode's endpoint), radius 2 m,
    # a miss costs 20 m: cost [[0, 23, 26], [23, 0, 23], [26, 23, 0]]; expected cost 13.74, 20.7, 14.26 -> mode 0
    # (the coverage's expected ADE, 2.94, 2.7, 3.06, takes the middle mode 1 first); then mode 2 leaves .1 * 23 =
    # 2.3 against mode 1's .44 * 23. Gains (M = [26, 23, 26]): .46 * 26, .44 * 26, .1 * 23, of 25.7.
    prob, loc = torch.tensor([[0.46, 0.1, 0.44]], dtype=torch.float64), _constant_paths([0, 3, 6])
    assert coverage_ranking(prob, loc)[0][0, 0] == 1
    order, weight = miss_ranking(prob, loc, torch.zeros_like(loc), cost_m=20.0, radius_m=2.0)
    assert order.tolist() == [[0, 2, 1]]
    np.testing.assert_allclose(weight.numpy(), [[11.96 / 25.7, 11.44 / 25.7, 2.3 / 25.7]], atol=1e-12)
    _, ranked, _, model_prob = rank_modes("miss", prob, loc, torch.zeros_like(loc), miss=(20.0, 2.0))
    assert ranked[0, :, 0, 0].tolist() == [0, 6, 3] and model_prob.tolist() == [[0.46, 0.44, 0.1]]


def test_laplace_grid_is_the_quantiles_of_a_grid():
    np.testing.assert_allclose(laplace_grid(2).numpy(), np.log(2) * np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]))
    x = laplace_grid(12)[:, 0].unique()                                    # [12] per axis
    cdf = torch.where(x < 0, 0.5 * torch.exp(x), 1 - 0.5 * torch.exp(-x))   # the standard Laplace CDF
    np.testing.assert_allclose(cdf.numpy(), (np.arange(12) + 0.5) / 12, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 4), st.integers(1, 8), st.integers(0, 10_000))
def test_miss_ranking_is_a_sorted_permutation_and_free_misses_cover_the_endpoints(b, k, seed):
    prob, loc = _random_modes(b, k, seed)
    order, weight = miss_ranking(prob, loc, loc.abs() + 0.1)
    assert (order.sort(1).values == torch.arange(k)).all()
    assert (weight.diff(dim=1) <= 1e-12).all() and (weight >= 0).all()
    np.testing.assert_allclose(weight.sum(1).numpy(), 1.0, atol=1e-12)
    first = miss_ranking(prob, loc, torch.zeros_like(loc), cost_m=0.0)[0][:, 0]       # expected endpoint error
    dist = torch.linalg.vector_norm(loc[:, :, None, -1] - loc[:, None, :, -1], dim=-1)  # [B, K, K]
    risk = (dist * prob[:, None]).sum(-1)                                             # [B, K]
    torch.testing.assert_close(risk.gather(1, first[:, None])[:, 0], risk.min(1).values)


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
    assert "rank_weight" in table.column_names and "rank_weight" not in pq.read_schema(outs["probability"]).names
    assert cov.meta["ranking"] == "coverage" and (np.diff(cov.prob, axis=1) <= 1e-12).all()
    np.testing.assert_array_equal(table.column("rank_weight").to_numpy().reshape(10, -1), cov.prob)
    model_prob = table.column("prob").to_numpy().reshape(10, -1)          # `prob` stays the model's
    np.testing.assert_array_equal(model_prob, cov.model_prob)
    # the same modes in another order: each coverage mode's model probability is that mode's in the other file
    for i in range(10):
        j = [int(np.argmin(np.abs(by_prob.local[i] - m).sum((1, 2)))) for m in cov.local[i]]
        assert sorted(j) == list(range(by_prob.num_modes))
        np.testing.assert_allclose(model_prob[i], by_prob.prob[i, j], atol=1e-9)
    res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / "best.pt"),
                                   "--out", str(tmp_path / "x.parquet"), "--ranking", "entropy"])
    assert res.exit_code == 2 and "unknown ranking 'entropy'" in res.output


def test_coverage_of_a_pooled_mixture_ranks_the_own_modes():
    # own modes at x = 0 and 10 (p = .5 each): a tie, kept in probability order (0 first). The mirrored view
    # puts its modes at 9 and 11: pooled p = .25 each at [0, 10, 9, 11]. Expected ADE left: 0 -> .25 * 30 =
    # 7.5, 10 -> .25 * 12 = 3, so 10 comes first; M = [10, 10, 9, 11], gains .25 * (0 + 10 + 8 + 10) = 7
    # and then .25 * 10 = 2.5.
    prob, loc = torch.tensor([[0.5, 0.5]], dtype=torch.float64), _constant_paths([0, 10])
    mixture = pooled_mixture(prob, loc, torch.tensor([[0.5, 0.5]], dtype=torch.float64), _constant_paths([9, 11]))
    np.testing.assert_allclose(mixture[0].numpy(), [[0.25] * 4])
    assert mixture[1][0, :, 0, 0].tolist() == [0, 10, 9, 11]
    assert coverage_ranking(prob, loc)[0].tolist() == [[0, 1]]
    order, weight = coverage_ranking(prob, loc, mixture)
    assert order.tolist() == [[1, 0]]
    np.testing.assert_allclose(weight.numpy(), [[7 / 9.5, 2.5 / 9.5]], atol=1e-12)
    with pytest.raises(ValueError, match="needs the coverage ranking"):
        rank_modes("probability", prob, loc, loc, mixture)


def test_mirrored_prediction_reranks_the_models_own_modes(tmp_path):
    from amdcli.data.samples import SampleSet

    samples = SampleSet.from_part(write_synthetic_root(tmp_path / "data", {"test": 8}, lanes=True) / "test")
    _checkpoint(tmp_path / "best.pt")
    predictor = AMDPredictor(tmp_path / "best.pt")
    plain = predictor.predict(samples, _recipe(predictor, "coverage", False, False), show_progress=False)
    mirrored = predictor.predict(samples, _recipe(predictor, "coverage", True, False), show_progress=False)
    assert mirrored.loc.shape == plain.loc.shape == (8, CFG.num_modes, 12, 2)
    reordered = False
    for i in range(8):       # the same modes (and model probabilities), in another order where the mirror moves them
        j = [int(np.argmin(np.abs(plain.loc[i] - m).sum((1, 2)))) for m in mirrored.loc[i]]
        assert sorted(j) == list(range(CFG.num_modes))
        np.testing.assert_allclose(mirrored.loc[i], plain.loc[i, j], atol=1e-12)
        np.testing.assert_allclose(mirrored.model_prob[i], plain.model_prob[i, j], atol=1e-12)
        reordered |= j != list(range(CFG.num_modes))
    assert reordered
    np.testing.assert_allclose(mirrored.prob.sum(1), 1.0, atol=1e-12)
    assert (np.diff(mirrored.prob, axis=1) <= 1e-12).all()


def test_predict_mirrors_by_default_only_a_model_trained_on_mirrored_scenes(tmp_path):
    part = write_synthetic_root(tmp_path / "data", {"test": 5}, lanes=True) / "test"
    _checkpoint(tmp_path / "plain.pt")
    mirrored = tmp_path / "mirrored.pt"
    _checkpoint(mirrored)
    ck = torch.load(mirrored, weights_only=True)
    ck["config"]["contrastive"] = {"augment": {"random_mirror": True}}
    torch.save(ck, mirrored)
    cases = (("plain.pt", [], False), ("mirrored.pt", [], True), ("mirrored.pt", ["--mirror", "off"], False),
             ("mirrored.pt", ["--ranking", "probability"], False), ("plain.pt", ["--mirror", "on"], True),
             ("mirrored.pt", ["--ranking", "miss"], False),              # the miss ranking mirrors to aggregate
             ("mirrored.pt", ["--ranking", "miss", "--aggregate", "on"], True))
    for n, (checkpoint, option, expected) in enumerate(cases):
        out = tmp_path / f"{n}.parquet"
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(tmp_path / checkpoint),
                                       "--out", str(out), *option])
        assert res.exit_code == 0, res.output
        assert load_predictions(out).meta["mirror"] is expected, (checkpoint, option)
    for option, message in ((["--mirror", "sideways"], "unknown mirror 'sideways'"),
                            (["--mirror", "on", "--ranking", "probability"], "needs the coverage or miss ranking"),
                            (["--ranking", "miss", "--set", "miss_radius_m=0"], "miss_radius_m > 0")):
        res = CliRunner().invoke(app, ["predict", str(part), "--checkpoint", str(mirrored), "--out",
                                       str(tmp_path / "x.parquet"), *option])
        assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "x.parquet").exists()


def test_nested_sets_come_first_hand_computed():
    # modes at x = 0, 1, 10, 2 with p = .1, .2, .3, .4: alone, mode 3 leaves the least expected ADE (2.8 against
    # 4.0, 3.2, 6.0). With nested [1] rank 0 must be mode 0; it leaves [0, 1, 10, 2]; then mode 2 leaves .2 + .8
    # = 1.0 (mode 1: 3.1, mode 3: 2.6), then mode 3 (.2 against .4), then 1. M = [10, 9, 10, 8]: gains .1*10 +
    # .2*8 + .4*6 = 5.0, .3*10 = 3.0, .4*2 = .8, .2*1 = .2, of 9.0.
    prob, loc = torch.tensor([[0.1, 0.2, 0.3, 0.4]], dtype=torch.float64), _constant_paths([0, 1, 10, 2])
    assert coverage_ranking(prob, loc)[0][0, 0] == 3
    order, weight = coverage_ranking(prob, loc, nested=[1])
    assert order.tolist() == [[0, 2, 3, 1]]
    np.testing.assert_allclose(weight.numpy(), [[5 / 9, 3 / 9, 0.8 / 9, 0.2 / 9]], atol=1e-12)
    assert rank_modes("probability", prob, loc, loc, nested=[1])[1][0, 0, 0, 0] == 2   # probability: unchanged


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 4), st.integers(4, 9), st.integers(0, 10_000))
def test_nested_sets_fill_their_own_ranks(b, k, seed):
    prob, loc = _random_modes(b, k, seed)
    order, weight = coverage_ranking(prob, loc, nested=[1, 3])
    assert (order[:, 0] == 0).all() and (order[:, 1:3].sort(1).values == torch.tensor([1, 2])).all()
    assert (order[:, 3:] >= 3).all() and (order.sort(1).values == torch.arange(k)).all()
    assert (weight.diff(dim=1) <= 1e-12).all() and (weight >= 0).all()
    np.testing.assert_allclose(weight.sum(1).numpy(), 1.0, atol=1e-12)


def test_predictor_keeps_the_nested_sets_of_its_model_first(tmp_path):
    from amdcli.data.samples import SampleSet

    samples = SampleSet.from_part(write_synthetic_root(tmp_path / "data", {"test": 8}, lanes=True) / "test")
    model = _checkpoint(tmp_path / "best.pt").eval()
    predictor = AMDPredictor(tmp_path / "best.pt")
    assert predictor.nested_modes == []
    predictor.meta["config"]["loss"] = {"nested_modes": [1]}        # as a run trained with loss.nested_modes saves
    fc = predictor.predict(samples, _recipe(predictor, "coverage", False, False), show_progress=False)
    with torch.inference_mode():
        ref = model(samples.batch(np.arange(8)))
    np.testing.assert_allclose(fc.loc[:, 0], ref.loc[:, 0].double().numpy(), atol=1e-5)   # mode 0 ranked first
