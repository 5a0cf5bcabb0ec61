"""`amd preprocess nuscenes` through the CLI (AgentFormer layout): output, counts on the real data, every refusal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image
from typer.testing import CliRunner

from amdcli.cli import app
from amdcli.data.samples import SampleSet

runner = CliRunner()


def scene_rows(n_frames: int = 20, targets=((1, 8), (2, 12))) -> list[str]:
    """Ego + 2 cars driving along +x inside the synthetic raster; targets: (agent, frame) flagged."""
    rows = []
    for f in range(n_frames):
        for a, (y, v) in {99: (-3.0, 9.0), 1: (0.0, 10.0), 2: (3.5, 8.0)}.items():
            if a == 2 and f < 3:
                continue
            flag = 1.0 if a == 99 or (a, f) in targets else 0.0
            rows.append(f"{f}.0 {a}.0 Car -1.0 -1.0 -1.0 -1.0 -1.0 -1.0 -1.0 1.9 1.5 4.5 {10 + v * f / 2:.3f} 0.9 "
                        f"{50 + y:.3f} 0.0 {flag} -1.0 -1.0")
    return rows


def write_agentformer(root: Path, scenes: dict[str, list[str]] | None = None) -> Path:
    """A small data set in the AgentFormer layout: label/{train,val}/scene-*.txt + map_0.1 rasters (3 px/m)."""
    scenes = scenes or {"train/scene-0301": scene_rows(), "train/scene-0302": scene_rows(), "val/scene-0003": scene_rows()}
    for name, rows in scenes.items():
        path = root / "label" / f"{name}.txt"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(rows) + "\n")
        layers = np.zeros((3, 360, 300), np.uint8)                    # [x, y]: 120 m x 100 m from (0, 0)
        layers[0, :, 135:165] = 255                                   # drivable road y in 45..55 m
        layers[2, :, 149:151] = 255                                   # lane divider at y = 50 m
        layers[1, :, 160:162] = 255                                   # road divider at y ~ 53.7 m
        (root / "map_0.1").mkdir(parents=True, exist_ok=True)
        scene = Path(name).name
        Image.fromarray(np.moveaxis(layers, 0, -1)[..., ::-1]).save(root / "map_0.1" / f"{scene}.png")
        (root / "map_0.1" / f"meta_{scene}.txt").write_text("0.00\n0.00\n3.00\n")
    return root


def run(*args: str):
    return runner.invoke(app, ["preprocess", "nuscenes", *map(str, args)])


def test_writes_parts_manifest_and_config(tmp_path):
    raw, out = write_agentformer(tmp_path / "raw"), tmp_path / "out"
    res = run(raw, "--out", out, "--workers", "1")
    assert res.exit_code == 0, res.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["source"]["layout"] == "agentformer" and manifest["dataset"] == "nuscenes"
    assert manifest["parts"]["train"]["samples"] == 4 and manifest["parts"]["val"]["samples"] == 2
    assert manifest["params"]["dt_s"] == 0.5 and manifest["params"]["history_steps"] == 5
    assert (out / "config.toml").is_file()
    s = SampleSet.from_part(out / "train")
    assert len(s) == 4 and s.history_steps == 5 and s.future_steps == 12 and s.dt_s == 0.5
    assert s.arrays["nbr_mask"].sum(1).tolist() == [2, 2, 2, 2]           # the other car and the ego
    assert s.arrays["lane_mask"].any(1).all()
    types = set(pq.read_table(out / "train" / "lanes.parquet").column("lane_type").to_pylist())
    assert types == {"lane_divider", "road_divider", "drivable_boundary"}
    assert np.abs(s.arrays["target_hist"][:, -1]).max() < 1e-6            # target frame origin = current position


def test_workers_give_the_same_tables(tmp_path):
    raw = write_agentformer(tmp_path / "raw")
    assert run(raw, "--out", tmp_path / "a", "--workers", "1").exit_code == 0
    assert run(raw, "--out", tmp_path / "b", "--workers", "2").exit_code == 0
    for part in ("train", "val"):
        for name in ("agents.parquet", "lanes.parquet"):
            assert pq.read_table(tmp_path / "a" / part / name).equals(pq.read_table(tmp_path / "b" / part / name))


def test_lanes_false_needs_no_maps(tmp_path):
    raw = write_agentformer(tmp_path / "raw")
    for f in (raw / "map_0.1").iterdir():
        f.unlink()
    res = run(raw, "--out", tmp_path / "out", "--set", "lanes=false")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "train" / "agents.parquet").is_file()
    assert not (tmp_path / "out" / "train" / "lanes.parquet").exists()


def test_overwrite(tmp_path):
    raw, out = write_agentformer(tmp_path / "raw"), tmp_path / "out"
    assert run(raw, "--out", out).exit_code == 0
    res = run(raw, "--out", out)
    assert res.exit_code == 2 and "already exists; pass --overwrite" in res.output
    res = run(raw, "--out", out, "--overwrite", "--set", "max_lanes=4")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "manifest.json").read_text())["params"]["max_lanes"] == 4


def _broken(tmp_path, edit) -> tuple[Path, Path]:
    raw = write_agentformer(tmp_path / "raw")
    edit(raw)
    return raw, tmp_path / "out"


def _replace_line(path: Path, i: int, new: str) -> None:
    lines = path.read_text().splitlines()
    lines[i] = new
    path.write_text("\n".join(lines) + "\n")


def _set_cell(path: Path, i: int, col: int, value: str) -> None:
    cells = path.read_text().splitlines()[i].split()
    cells[col] = value
    _replace_line(path, i, " ".join(cells))


SCENE = "label/train/scene-0302.txt"
BAD = {
    "missing dir": (lambda raw: None, "{raw}/nope", "{raw}/nope: no such folder"),
    "unknown layout": (lambda raw: (raw / "label").rename(raw / "labels"), "{raw}", "unknown nuScenes layout"),
    "non-numeric": (lambda raw: _set_cell(raw / SCENE, 6, 13, "12,5"), "{raw}",
                    f"{{raw}}/{SCENE}: line 7: non-numeric value '12,5' in column 13 (x)"),
    "short row": (lambda raw: _replace_line(raw / SCENE, 4, "1.0 1.0 Car 3.0"), "{raw}",
                  f"{{raw}}/{SCENE}: line 5: 4 columns, expected 18 or 20"),
    "nan": (lambda raw: _set_cell(raw / SCENE, 9, 15, "NaN"), "{raw}", f"{{raw}}/{SCENE}: line 10: NaN/inf in column 15 (y)"),
    "inf": (lambda raw: _set_cell(raw / SCENE, 2, 16, "inf"), "{raw}", f"{{raw}}/{SCENE}: line 3: NaN/inf in column 16 (yaw)"),
    "duplicate": (lambda raw: _set_cell(raw / SCENE, 3, 0, "0.0"), "{raw}",
                  f"{{raw}}/{SCENE}: line 4: duplicate row for frame 0, agent 1 (first at line 2)"),
    "no target": (lambda raw: (raw / SCENE).write_text("\n".join(scene_rows(targets=())) + "\n"), "{raw}",
                  f"{{raw}}/{SCENE}: no usable prediction target"),
    "empty scene file": (lambda raw: (raw / SCENE).write_text(""), "{raw}", f"{{raw}}/{SCENE}: is empty"),
    "no scene files": (lambda raw: [p.unlink() for p in (raw / "label" / "val").iterdir()], "{raw}",
                       "{raw}/label/val: has no scene-*.txt label files"),
    "missing map png": (lambda raw: (raw / "map_0.1" / "scene-0003.png").unlink(), "{raw}",
                        "{raw}/map_0.1/scene-0003.png: map file not found (pass --set lanes=false"),
    "missing map meta": (lambda raw: (raw / "map_0.1" / "meta_scene-0301.txt").unlink(), "{raw}",
                         "{raw}/map_0.1/meta_scene-0301.txt: map file not found"),
    "missing map dir": (lambda raw: [p.unlink() for p in (raw / "map_0.1").iterdir()] and (raw / "map_0.1").rmdir(),
                        "{raw}", "{raw}/map_0.1: map folder not found"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_one_line_exit_2_nothing_left(tmp_path, case):
    edit, where, message = BAD[case]
    raw, out = _broken(tmp_path, edit)
    res = run(where.format(raw=raw), "--out", out, "--workers", "2")
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message.format(raw=raw) in lines[0], res.output
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_bad_config_key(tmp_path):
    res = run(write_agentformer(tmp_path / "raw"), "--out", tmp_path / "out", "--set", "max_lane=3")
    assert res.exit_code == 2 and "unknown config key 'max_lane'" in res.output
    res = run(tmp_path / "raw", "--out", tmp_path / "out", "--set", "nodes_per_lane=1", "--set", "lane_spacing_m=0")
    assert res.exit_code == 2 and "config: nodes_per_lane, lane_spacing_m out of range" in res.output
    assert not (tmp_path / "out").exists()


def test_real_mini_with_lanes(nuscenes_pred_raw, tmp_path):
    mini = nuscenes_pred_raw / "mini"
    res = run(mini, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    for part in ("train", "val"):
        flagged = sum(ln.split()[1] != "99.0" and ln.split()[17] == "1.0"
                      for f in (mini / "label" / part).glob("scene-*.txt") for ln in f.read_text().splitlines() if ln)
        assert manifest["parts"][part]["samples"] == flagged
        s = SampleSet.from_part(tmp_path / "out" / part)
        assert s.arrays["lane_mask"].sum(1).min() > 0                   # every target has lanes near it


def test_real_counts_match_the_prediction_challenge(nuscenes_pred_raw, tmp_path):
    """All 613 scenes (agents only, to keep the test short): one sample per flagged non-ego row."""
    res = run(nuscenes_pred_raw, "--out", tmp_path / "out", "--set", "lanes=false")
    assert res.exit_code == 0, res.output
    parts = json.loads((tmp_path / "out" / "manifest.json").read_text())["parts"]
    for part in ("train", "val"):
        flagged = 0
        for f in (nuscenes_pred_raw / "label" / part).glob("scene-*.txt"):
            cols = [ln.split() for ln in f.read_text().splitlines() if ln.strip()]
            flagged += sum(c[1] != "99.0" and float(c[17]) == 1.0 for c in cols)
        assert parts[part]["samples"] == flagged
    assert parts["train"]["samples"] == 32186 and parts["val"]["samples"] == 9041
    assert set(parts) == {"train", "val", "mini_train", "mini_val"}
    ids = pq.read_table(tmp_path / "out" / "val" / "agents.parquet", columns=["sample_id", "is_target"])
    target_ids = np.asarray(ids.column("sample_id").to_pylist())[ids.column("is_target").to_numpy()]
    assert len(set(target_ids)) == 9041
