"""The official nuScenes layout: the fixture is real in schema (nuscenes-devkit loads it), and
`amd preprocess nuscenes` on it agrees with what the devkit's PredictHelper says."""

from __future__ import annotations

import builtins
import shutil
import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.samples import SampleSet
from amdcli.data.schema import fixed_to_numpy
from nuscenes_official_fixture import AGENTS, FRAMES, SCENES, TARGETS, token, write_official_fixture

nuscenes = pytest.importorskip("nuscenes")
from nuscenes.eval.prediction.splits import get_prediction_challenge_split  # noqa: E402
from nuscenes.map_expansion.map_api import NuScenesMap  # noqa: E402
from nuscenes.nuscenes import NuScenes  # noqa: E402
from nuscenes.prediction import PredictHelper  # noqa: E402

runner = CliRunner()


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    return write_official_fixture(tmp_path_factory.mktemp("nus") / "nuscenes", "v1.0-mini")


@pytest.fixture(scope="module")
def mini_out(mini, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "nus"
    res = runner.invoke(app, ["preprocess", "nuscenes", str(mini), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_devkit_loads_the_fixture(mini):
    nusc = NuScenes("v1.0-mini", dataroot=str(mini), verbose=False)
    assert len(nusc.scene) == 2 and len(nusc.sample) == 2 * FRAMES
    helper = PredictHelper(nusc)
    tokens = get_prediction_challenge_split("mini_train", dataroot=str(mini))
    assert len(tokens) == len(TARGETS) and len(get_prediction_challenge_split("mini_val", dataroot=str(mini))) == 4
    inst, sample = tokens[0].split("_")
    fut = helper.get_future_for_agent(inst, sample, 6, in_agent_frame=False)
    assert fut.shape == (12, 2) and np.allclose(np.diff(fut[:, 0]), 5.0)      # "lead" at 10 m/s, 0.5 s steps
    assert helper.get_map_name_from_sample_token(sample) == "singapore-onenorth"
    nmap = NuScenesMap(dataroot=str(mini), map_name="singapore-onenorth")
    lanes = nmap.get_records_in_radius(330.0, 600.0, 30.0, ["lane", "lane_connector"])
    assert len(lanes["lane"]) == 2
    poses = nmap.discretize_lanes([nmap.lane_connector[0]["token"]], 1.0)
    end = np.asarray(next(iter(poses.values())))[-1]
    assert np.allclose(end[:2], [390.0, 610.0], atol=1e-6)                    # the quarter turn of radius 10
    assert nmap.get_outgoing_lane_ids(nmap.lane[0]["token"]) == [nmap.lane_connector[0]["token"]]


def test_trainval_fixture_has_the_three_prediction_splits(tmp_path):
    root = write_official_fixture(tmp_path / "nus", "v1.0-trainval")
    for split in ("train", "train_val", "val"):
        assert len(get_prediction_challenge_split(split, dataroot=str(root))) == len(TARGETS)
    res = runner.invoke(app, ["preprocess", "nuscenes", str(root), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    parts = json.loads((tmp_path / "out" / "manifest.json").read_text())["parts"]
    assert {k: v["samples"] for k, v in parts.items()} == {"train": 4, "train_val": 4, "val": 4}


def test_samples_agree_with_predict_helper(mini, mini_out):
    manifest = json.loads((mini_out / "manifest.json").read_text())
    assert manifest["source"]["layout"] == "devkit"
    assert {k: v["samples"] for k, v in manifest["parts"].items()} == {"mini_train": 4, "mini_val": 4}
    helper = PredictHelper(NuScenes("v1.0-mini", dataroot=str(mini), verbose=False))
    t = pq.read_table(mini_out / "mini_train" / "agents.parquet")
    tgt = t.filter(t.column("is_target"))
    assert tgt.column("sample_id").to_pylist() == get_prediction_challenge_split("mini_train", dataroot=str(mini))
    hist = np.stack([fixed_to_numpy(tgt.column("hist_x"), 5), fixed_to_numpy(tgt.column("hist_y"), 5)], -1)
    fut = np.stack([fixed_to_numpy(tgt.column("fut_x"), 12), fixed_to_numpy(tgt.column("fut_y"), 12)], -1)
    hmask, fmask = fixed_to_numpy(tgt.column("hist_mask"), 5, bool), fixed_to_numpy(tgt.column("fut_mask"), 12, bool)
    for i, sid in enumerate(tgt.column("sample_id").to_pylist()):
        inst, sample = sid.split("_")   # the devkit skips frames where the agent is not annotated; we mask them
        np.testing.assert_allclose(fut[i][fmask[i]], helper.get_future_for_agent(inst, sample, 6, in_agent_frame=False))
        past = helper.get_past_for_agent(inst, sample, 2, in_agent_frame=False)[::-1]   # devkit: newest first
        np.testing.assert_allclose(hist[i, :4][hmask[i, :4]], past)
        ann = helper.get_sample_annotation(inst, sample)
        assert tgt.column("origin_x")[i].as_py() == ann["translation"][0]


def test_neighbours_types_and_masks(mini_out):
    t = pq.read_table(mini_out / "mini_train" / "agents.parquet").to_pylist()
    first = [r for r in t if r["sample_id"] == t[0]["sample_id"]]
    scene = SCENES["v1.0-mini"][0][0]
    names = {token("inst", scene, a): a for a in AGENTS} | {"ego": "ego"}
    # "lead" at frame 4 (x = 40): walker 6.5 m, truck 14.4 m, ego 22.3 m; "far" 200 m out, the cone is no agent
    assert [names[r["agent_id"]] for r in first] == ["lead", "walker", "side", "ego"]
    assert [r["agent_type"] for r in first] == ["car", "pedestrian", "truck", "car"]
    side = first[2]
    assert side["hist_mask"] == [False, False, False, True, True]              # "side" appears at frame 3
    side_target = [r for r in t if r["is_target"] and names[r["agent_id"]] == "side"][0]
    assert side_target["fut_mask"][1] is False and sum(side_target["fut_mask"]) == 11   # missing at frame 9
    assert first[0]["length"] == 4.6 and first[0]["width"] == 1.9


def test_lanes_have_centerlines_connectors_and_adjacency(mini_out):
    lanes = pq.read_table(mini_out / "mini_train" / "lanes.parquet")
    assert set(lanes.column("lane_type").to_pylist()) == {"lane_centerline", "lane_connector"}
    s = SampleSet.from_part(mini_out / "mini_train")
    adj, types = s.arrays["lane_adj"], s.arrays["lane_type"]
    assert (adj == adj.transpose(0, 2, 1)).all() and adj.any()
    # the sample of "side" at frame 7 (x = 38, lane y = 3.5) sees both lanes; its nearest segment is on its lane
    i = 3
    nodes = s.arrays["lane_nodes"][i][s.arrays["lane_mask"][i]]                # target frame
    assert np.abs(nodes[0, :, 1]).min() < 1e-6
    conn = types[i] == 2
    assert not conn.any() or adj[i][conn].any()


def test_missing_files_and_devkit(mini, tmp_path, monkeypatch):
    def invoke(root, *extra):
        return runner.invoke(app, ["preprocess", "nuscenes", str(root), "--out", str(tmp_path / "out"), *extra])

    broken = write_official_fixture(tmp_path / "a", "v1.0-mini")
    (broken / "maps" / "expansion" / "boston-seaport.json").unlink()
    res = invoke(broken)
    assert res.exit_code == 2 and "boston-seaport.json: map expansion file not found" in res.output
    assert not (tmp_path / "out").exists()
    assert invoke(broken, "--set", "lanes=false").exit_code == 0
    assert not (tmp_path / "out" / "mini_val" / "lanes.parquet").exists()
    shutil.rmtree(tmp_path / "out")
    broken = write_official_fixture(tmp_path / "b", "v1.0-mini")
    (broken / "maps" / "prediction" / "prediction_scenes.json").unlink()
    res = invoke(broken)
    assert res.exit_code == 2 and "prediction_scenes.json: prediction split file not found" in res.output
    broken = write_official_fixture(tmp_path / "c", "v1.0-mini")
    split = broken / "maps" / "prediction" / "prediction_scenes.json"
    split.write_text(json.dumps({"scene-0061": ["0" * 32 + "_" + "1" * 32]}))
    res = invoke(broken)
    assert res.exit_code == 2 and "1 'mini_train' target(s) have no annotation" in res.output
    broken = write_official_fixture(tmp_path / "e", "v1.0-mini")
    cone = f"{token('inst', 'scene-0061', 'cone')}_{token('sample', 'scene-0061', 5)}"
    (broken / "maps" / "prediction" / "prediction_scenes.json").write_text(json.dumps({"scene-0061": [cone]}))
    res = invoke(broken)
    assert res.exit_code == 2 and "1 'mini_train' target(s) are not of an agent category" in res.output, res.output
    broken = write_official_fixture(tmp_path / "d", "v1.0-mini")
    (broken / "v1.0-mini" / "sample.json").write_text("[{")
    res = invoke(broken)
    assert res.exit_code == 2 and "nuscenes-devkit cannot load these tables" in res.output

    real_import = builtins.__import__

    def no_devkit(name, *args, **kwargs):
        if name.startswith("nuscenes"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_devkit)
    res = invoke(mini)
    assert res.exit_code == 2 and "pip install 'amdcli[nuscenes]'" in res.output


def test_yaw_of_quaternions():
    from amdcli.preprocess.nuscenes_devkit import _yaw
    from nuscenes_official_fixture import quaternion

    yaws = np.array([0.0, 1.2, -2.5, np.pi / 2])
    assert np.allclose(_yaw(np.array([quaternion(y) for y in yaws])), yaws)
    # the devkit's own convention (pyquaternion yaw_pitch_roll) agrees
    from pyquaternion import Quaternion
    assert np.isclose(Quaternion(quaternion(-2.5)).yaw_pitch_roll[0], -2.5)
