"""`amd predict SCENE` on raw tracks: tracks cut from a real ETH/UCY test scene (accuracy against the true
future, and the same windowing as `amd preprocess eth-ucy`), resampling to the model's rate, and every refusal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.predict.predictions_io import load_predictions
from amdcli.preprocess.raw_tracks import SceneWindow, read_tracks, scene_rows
from conftest import real_data
from bad_input import one_error_line as _one_error

runner = CliRunner()
ZARA_FPS = 25.0                 # ETH/UCY frame ids count video frames at 25 fps; annotations every 10 (0.4 s)
CUTS = range(1000, 8000, 500)   # current frames of the scenes cut from crowds_zara01 (zara1 test)


def _zara() -> np.ndarray:
    return np.loadtxt(real_data("eth_ucy", "zara1", "test", "crowds_zara01.txt"))       # [R, 4] frame ped x y


def _write(path: Path, rows: np.ndarray, **extra) -> Path:
    cols = {"frame": rows[:, 0].astype(np.int64), "agent_id": rows[:, 1].astype(np.int64).astype(str),
            "x": rows[:, 2], "y": rows[:, 3], **extra}
    pq.write_table(pa.table(cols), path)
    return path


def _predict(*args):
    res = runner.invoke(app, ["predict", *map(str, args)])
    assert res.exit_code == 0, res.output
    return res


@pytest.mark.parametrize("model", [["--model", "cv"], ["--checkpoint", "eth-ucy-zara1"]], ids=["cv", "shipped"])
def test_real_eth_ucy_scene_best_mode_ends_within_a_metre(tmp_path, monkeypatch, model):
    """Scenes cut from the real zara1 test file (history only); minFDE of the CV baseline and of the shipped
    model that held zara1 out, against the true positions 4.8 s later, over every predicted agent of every cut."""
    if model[0] == "--checkpoint":
        from amdcli.zoo import list_models

        monkeypatch.delenv("AMD_ZOO_DIR")                                    # the package's own zoo
        if model[1] not in {m.name for m in list_models()}:
            pytest.skip(f"{model[1]} is not shipped")
    raw = _zara()
    errors = []
    for f0 in CUTS:
        scene = _write(tmp_path / f"cut{f0}.parquet", raw[(raw[:, 0] <= f0) & (raw[:, 0] > f0 - 120)])
        res = runner.invoke(app, ["predict", str(scene), *model, "--fps", str(ZARA_FPS)])
        if res.exit_code == 2 and "no agent present at the last time stamp" in res.output:
            continue                                                         # nobody walked 3.2 s up to f0
        assert res.exit_code == 0, res.output
        table = pq.read_table(tmp_path / f"cut{f0}.predictions.parquet")
        pred = load_predictions(tmp_path / f"cut{f0}.predictions.parquet")
        agent = np.asarray(table.column("agent_id").to_pylist())[table.column("mode").to_numpy() == 0]
        assert np.allclose(table.column("timestamp").to_numpy(), f0 / ZARA_FPS)
        truth = raw[raw[:, 0] == f0 + 120]                                   # 12 steps of 10 frames later
        where = {str(int(p)): xy for p, xy in zip(truth[:, 1], truth[:, 2:])}
        for a, xy in zip(agent, pred.xy):
            if a in where:
                errors.append(np.min(np.linalg.norm(xy[:, -1] - where[a], axis=-1)))
    assert len(errors) >= 30
    print(f"{model[-1]} minFDE over {len(errors)} agents of {len(CUTS)} cuts: {np.mean(errors):.3f} m")
    assert np.mean(errors) < (1.1 if model[0] == "--model" else 0.5), np.mean(errors)   # measured 0.98, 0.31


def test_same_windowing_as_preprocess(tmp_path):
    """CV on a cut equals CV on the sample `amd preprocess eth-ucy` makes of the same pedestrian and frame."""
    text = real_data("eth_ucy", "zara1", "test", "crowds_zara01.txt").read_text()
    for subset in ("train", "val", "test"):
        (tmp_path / "raw" / "zara1" / subset).mkdir(parents=True)
        (tmp_path / "raw" / "zara1" / subset / "crowds_zara01.txt").write_text(text)
    res = runner.invoke(app, ["preprocess", "eth-ucy", str(tmp_path / "raw"), "--out", str(tmp_path / "data"),
                              "--workers", "1"])
    assert res.exit_code == 0, res.output
    _predict(tmp_path / "data" / "zara1" / "test", "--model", "cv", "--out", tmp_path / "part.parquet")
    part = load_predictions(tmp_path / "part.parquet")
    raw = _zara()
    f0 = 3000
    _predict(_write(tmp_path / "cut.parquet", raw[raw[:, 0] <= f0]), "--model", "cv", "--fps", ZARA_FPS)
    table = pq.read_table(tmp_path / "cut.predictions.parquet")
    scene = load_predictions(tmp_path / "cut.predictions.parquet")
    agents = table.column("agent_id").to_pylist()
    by_id = {s: i for i, s in enumerate(part.sample_id)}
    matched = 0
    for a, xy in zip(agents, scene.xy):
        sid = f"zara1/test/crowds_zara01/{f0}/{a}"
        if sid in by_id:                                                   # preprocess also needs the future
            np.testing.assert_allclose(xy, part.xy[by_id[sid]], atol=1e-9)
            matched += 1
    assert matched >= 2


def _track(rate_hz: float, seconds: float = 4.0, agents: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds + 1e-9, 1.0 / rate_hz)
    ts, ids = np.meshgrid(t, np.arange(agents), indexing="ij")
    x = 1.2 * ts + 0.1 * ts ** 2 + 3.0 * ids
    return ts.ravel(), ids.ravel(), np.stack([x.ravel(), np.sin(ts.ravel()) + ids.ravel()], -1)


def test_faster_input_is_resampled_to_the_model_rate(tmp_path):
    """A 10 Hz track gives the 2.5 Hz model the same history as a 2.5 Hz one (the grid hits its stamps);
    a 12.5 Hz track interpolates between stamps, exact for the linear part of the motion."""
    window = SceneWindow(8, 12, 0.4, 16)
    rows = {}
    for hz in (2.5, 10.0, 12.5):
        t, a, xy = _track(hz)
        path = tmp_path / f"t{hz}.csv"
        lines = ["timestamp,agent_id,x,y"] + [f"{ti!r},{ai},{x!r},{y!r}" for ti, ai, (x, y) in zip(t, a, xy)]
        path.write_text("\n".join(lines) + "\n")
        rows[hz] = scene_rows(read_tracks(path), window, "s")[0]
    np.testing.assert_allclose(rows[10.0].hist_xy, rows[2.5].hist_xy, atol=1e-9)
    np.testing.assert_allclose(rows[12.5].hist_xy[..., 0], rows[2.5].hist_xy[..., 0], atol=0.01)
    assert rows[2.5].hist_mask.all() and rows[2.5].is_target.sum() == 2




@pytest.mark.parametrize("case, needles", [
    ("coarse", ("coarser than the model's 0.4 s step",)),
    ("no_xy", ("missing columns: x",)),
    ("frames", ("--fps",)),
    ("short", ("no agent present at the last time stamp", "3.2 s of history")),
    ("type", ("unknown agent_type", "pedestrian, vehicle, cyclist")),
    ("twice", ("two rows at the same time stamp",)),
])
def test_refusals(tmp_path, case, needles):
    t, a, xy = _track(2.5)
    cols = {"timestamp": t, "agent_id": a.astype(str), "x": xy[:, 0], "y": xy[:, 1]}
    if case == "coarse":
        t, a, xy = _track(1.0, seconds=12.0)                                 # 1 Hz for a 2.5 Hz model
        cols = {"timestamp": t, "agent_id": a.astype(str), "x": xy[:, 0], "y": xy[:, 1]}
    elif case == "no_xy":
        cols.pop("x")
    elif case == "frames":
        cols["frame"] = (cols.pop("timestamp") * 10).astype(np.int64)
    elif case == "short":
        keep = cols["timestamp"] >= 2.0
        cols = {k: v[keep] for k, v in cols.items()}
    elif case == "type":
        cols["agent_type"] = np.full(len(t), "spaceship")
    elif case == "twice":
        cols = {k: np.r_[v, v[:1]] for k, v in cols.items()}
    pq.write_table(pa.table(cols), tmp_path / "scene.parquet")
    _one_error(runner.invoke(app, ["predict", str(tmp_path / "scene.parquet"), "--model", "cv"]), *needles)
