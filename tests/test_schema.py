"""The data contract: table building, metadata checks, tensorisation into SampleSet."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from amdcli.atomic import write_parquet
from amdcli.data.frames import to_global
from amdcli.data.manifest import part_dirs
from amdcli.data.samples import SampleSet
from amdcli.data.schema import (SCHEMA_VERSION, agents_table, read_checked, with_metadata)
from amdcli.data.synthetic import synthetic_rows, write_synthetic_root
from amdcli.errors import AmdInputError


def test_agents_table_roundtrip_and_sampleset(tmp_path):
    root = write_synthetic_root(tmp_path / "pre", {"train": 20, "test": 5}, lanes=True, n_neighbors=2)
    parts = part_dirs(root)
    assert set(parts) == {"train", "test"}
    ds = SampleSet.from_part(parts["train"])
    assert len(ds) == 20
    a = ds.arrays
    assert a["target_hist"].shape == (20, 8, 2) and a["target_fut"].shape == (20, 12, 2)
    assert a["nbr_hist"].shape == (20, 2, 8, 2) and a["nbr_mask"].all() and np.isnan(a["nbr_size"]).all()
    assert a["lane_nodes"].shape == (20, 4, 10, 2) and a["lane_adj"][:, 0, 1].all() and not a["lane_adj"][:, 0, 2].any()
    # the target's current position is the frame origin and its last step points along +x
    np.testing.assert_allclose(a["target_hist"][:, -1], 0.0, atol=1e-5)
    # lossless back to the global frame
    rows = synthetic_rows(20, n_neighbors=2, seed=0, scene="synthetic-train")
    back = to_global(a["target_fut"].astype(np.float64), a["origin"][:, None], a["rotation"][:, None])
    np.testing.assert_allclose(back, rows.fut_xy[rows.is_target], atol=1e-4)  # float32 tensors
    b = ds.batch(np.array([3, 1]))
    assert b.target_hist.shape == (2, 8, 2) and b.index.tolist() == [3, 1]
    # pandas-free readers see plain columns
    t = pq.read_table(parts["train"] / "agents.parquet")
    assert t.column("hist_x").type.list_size == 8


def test_read_checked_refuses_foreign_kind_and_version(tmp_path):
    rows = synthetic_rows(3)
    table = agents_table(rows, 0.4)
    write_parquet(with_metadata(table, "tails", "label-tail"), tmp_path / "tails.parquet")
    with pytest.raises(AmdInputError, match="expected 'agents'"):
        read_checked(tmp_path / "tails.parquet", "agents")
    meta = {b"amdcli": json.dumps({"kind": "agents", "stage": "preprocess", "schema_version": SCHEMA_VERSION + 1}).encode()}
    write_parquet(table.replace_schema_metadata(meta), tmp_path / "v2.parquet")
    with pytest.raises(AmdInputError, match="schema version"):
        read_checked(tmp_path / "v2.parquet", "agents")
    (tmp_path / "junk.parquet").write_text("not parquet")
    with pytest.raises(AmdInputError, match="not a Parquet file"):
        read_checked(tmp_path / "junk.parquet", "agents")
    with pytest.raises(AmdInputError, match="file not found"):
        read_checked(tmp_path / "missing.parquet", "agents")


def test_scene_file_takes_only_its_own_lanes_from_the_part(tmp_path):
    root = write_synthetic_root(tmp_path / "pre", {"train": 6}, lanes=True, n_neighbors=1)
    part = part_dirs(root)["train"]
    t = pq.read_table(part / "agents.parquet")
    wanted = ["synthetic-train_000004", "synthetic-train_000001"]
    scene = t.filter(pc.is_in(t.column("sample_id"), value_set=pa.array(wanted)))
    write_parquet(scene.replace_schema_metadata(t.schema.metadata), part / "scene.parquet")
    whole, one = SampleSet.from_part(part), SampleSet.from_part(part / "scene.parquet")
    assert list(one.sample_id) == ["synthetic-train_000001", "synthetic-train_000004"]
    np.testing.assert_array_equal(one.arrays["lane_nodes"], whole.arrays["lane_nodes"][[1, 4]])
    np.testing.assert_array_equal(one.arrays["lane_adj"], whole.arrays["lane_adj"][[1, 4]])
