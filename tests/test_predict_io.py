"""predictions.parquet: modes sorted by probability, round trip, refusal of malformed files."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from amdcli.atomic import write_parquet
from amdcli.data.schema import table_metadata, with_metadata
from amdcli.errors import AmdInputError
from amdcli.predict.predictions_io import load_predictions, predictions_table, read_predictions, sort_modes


def _arrays(s=3, k=4, t=5, seed=0):
    rng = np.random.default_rng(seed)
    prob = rng.dirichlet(np.ones(k), s)
    local = rng.normal(size=(s, k, t, 2))
    return (np.array([f"s{i}" for i in range(s)], object), prob, local + 100.0, local,
            np.abs(rng.normal(size=(s, k, t, 2))) + 0.1)


def test_sort_modes_by_hand():
    prob = np.array([[0.2, 0.5, 0.3]])
    traj = np.array([[[0.0], [1.0], [2.0]]])           # [1, 3, 1]
    p, t = sort_modes(prob, traj)
    assert p.tolist() == [[0.5, 0.3, 0.2]]
    assert t[0, :, 0].tolist() == [1.0, 2.0, 0.0]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), s=st.integers(1, 6), k=st.integers(1, 6), t=st.integers(1, 8))
def test_round_trip_sorted_and_consistent(tmp_path_factory, seed, s, k, t):
    sid, prob, xy, local, scale = _arrays(s, k, t, seed)
    path = tmp_path_factory.mktemp("p") / "predictions.parquet"
    write_parquet(predictions_table(sid, prob, xy, local, scale, model="m", dt_s=0.4), path)
    p = load_predictions(path)
    assert list(p.sample_id) == list(sid)
    assert (np.diff(p.prob, axis=1) <= 0).all()
    np.testing.assert_allclose(p.prob.sum(1), 1.0)
    for i in range(s):   # each stored mode is one of the inputs, with its own trajectory and scale
        for j in range(k):
            src = int(np.flatnonzero(np.isclose(prob[i], p.prob[i, j]))[0])
            np.testing.assert_array_equal(p.local[i, j], local[i, src])
            np.testing.assert_array_equal(p.xy[i, j], xy[i, src])
            np.testing.assert_array_equal(p.scale[i, j], scale[i, src])
    assert p.meta["model"] == "m" and p.meta["future_steps"] == t and p.meta["num_modes"] == k


def test_table_columns_and_row_order(tmp_path):
    sid, prob, xy, local, scale = _arrays(2, 3, 4)
    table = predictions_table(sid, prob, xy, local, scale, model="m", dt_s=0.5, checkpoint="x.pt")
    assert table.column("sample_id").to_pylist() == ["s0"] * 3 + ["s1"] * 3
    assert table.column("mode").to_pylist() == [0, 1, 2, 0, 1, 2]
    assert table.schema.field("pred_x").type == pa.list_(pa.float64(), 4)
    meta = table_metadata(table)
    assert (meta["kind"], meta["stage"], meta["checkpoint"], meta["dt_s"]) == ("predictions", "predict", "x.pt", 0.5)


def test_rows_in_any_order_are_read_back(tmp_path):
    sid, prob, xy, local, scale = _arrays(3, 2, 4)
    table = predictions_table(sid, prob, xy, local, scale, model="m", dt_s=0.4)
    shuffled = table.take(pa.array([5, 0, 3, 1, 4, 2]))
    write_parquet(shuffled, tmp_path / "a.parquet")
    write_parquet(table, tmp_path / "b.parquet")
    a, b = load_predictions(tmp_path / "a.parquet"), load_predictions(tmp_path / "b.parquet")
    order = [list(b.sample_id).index(x) for x in a.sample_id]
    np.testing.assert_array_equal(a.xy, b.xy[order])
    np.testing.assert_array_equal(a.prob, b.prob[order])


def test_rank_weight_orders_the_modes_and_prob_stays_the_models(tmp_path):
    # two modes: the model finds mode a likelier (0.7), the ranking puts b first (weight 0.6)
    sid, prob, xy, local, scale = _arrays(1, 2, 3)
    prob, weight = np.array([[0.7, 0.3]]), np.array([[0.4, 0.6]])
    table = predictions_table(sid, prob, xy, local, scale, model="m", dt_s=0.4, rank_weight=weight)
    assert table.column("prob").to_pylist() == [0.3, 0.7] and table.column("rank_weight").to_pylist() == [0.6, 0.4]
    write_parquet(table, tmp_path / "new.parquet")
    p = load_predictions(tmp_path / "new.parquet")
    assert p.prob.tolist() == [[0.6, 0.4]] and p.mode_prob.tolist() == [[0.3, 0.7]]
    np.testing.assert_array_equal(p.local[0, 0], local[0, 1])
    # the earlier layout (the weight in `prob`, the model's in `model_prob`) reads the same
    old = (table.drop_columns(["prob", "rank_weight"]).append_column("prob", table.column("rank_weight"))
           .append_column("model_prob", table.column("prob")))
    write_parquet(old, tmp_path / "old.parquet")
    q = load_predictions(tmp_path / "old.parquet")
    assert q.prob.tolist() == p.prob.tolist() and q.mode_prob.tolist() == p.mode_prob.tolist()
    np.testing.assert_array_equal(q.local, p.local)


def test_refuses_bad_probabilities():
    sid, prob, xy, local, scale = _arrays()
    with pytest.raises(ValueError):
        predictions_table(sid, prob * 2, xy, local, scale, model="m", dt_s=0.4)


def test_refuses_missing_mode_duplicate_and_wrong_kind(tmp_path):
    sid, prob, xy, local, scale = _arrays(2, 3, 4)
    table = predictions_table(sid, prob, xy, local, scale, model="m", dt_s=0.4)
    write_parquet(table.slice(0, 5), tmp_path / "missing.parquet")
    with pytest.raises(AmdInputError, match="numbered 0..K-1 once each"):
        load_predictions(tmp_path / "missing.parquet")
    dup = pa.concat_tables([table.slice(0, 1), table.slice(0, 1), table.slice(2, 4)])
    write_parquet(dup, tmp_path / "dup.parquet")
    with pytest.raises(AmdInputError, match="appears twice"):
        load_predictions(tmp_path / "dup.parquet")
    write_parquet(with_metadata(table, "tails", "label-tail"), tmp_path / "tails.parquet")
    with pytest.raises(AmdInputError, match="expected 'predictions'"):
        read_predictions(tmp_path / "tails.parquet")
    pq.write_table(table.replace_schema_metadata({}), tmp_path / "plain.parquet")
    with pytest.raises(AmdInputError, match="no amdcli metadata"):
        read_predictions(tmp_path / "plain.parquet")
