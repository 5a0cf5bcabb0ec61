"""The smoke version of tools/reproduce.sh and tools/ablations.sh on a slice of the real data (a tiny
schedule: 1 epoch on 256 samples, a small model), then tools/make_results.py on what they wrote.

Checks what the scripts promise: every stage ran (timings.tsv), the report is where the script says, it covers
every test sample of the slice, the constant-velocity figures equal a computation straight from the raw text
files, the ablation script reuses a full-model run of the same schedule, and docs/results.md's generator puts the
measured figures (and only those) next to the paper's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.command_stubs import write_stub
from tests.conftest import real_data

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import make_results
import tail_stats


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"   # the venv's `amd`
    env.pop("AMD", None)
    env["COLUMNS"] = "200"
    return env


def _run(*args: str) -> subprocess.CompletedProcess:
    res = subprocess.run([str(a) for a in args], check=False, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return res


def _cv_from_raw(raw_test: Path, sample_ids: list[str]) -> tuple[float, float]:
    """Mean ADE/FDE of constant velocity (last step, 12 steps) for samples "zara1/test/<file>/<frame>/<ped>"."""
    pos = {}
    for f in raw_test.glob("*.txt"):
        rows = np.loadtxt(f)
        pos[f.stem] = {(int(fr), int(p)): (x, y) for fr, p, x, y in rows}
    ades, fdes = [], []
    for sid in sample_ids:
        _, _, stem, frame, ped = sid.split("/")
        frame, ped, p = int(frame), int(ped), pos[stem]
        now, prev = np.array(p[(frame, ped)]), np.array(p[(frame - 10, ped)])
        gt = np.array([p[(frame + 10 * k, ped)] for k in range(1, 13)])
        pred = now + np.arange(1, 13)[:, None] * (now - prev)
        err = np.linalg.norm(pred - gt, axis=1)
        ades.append(err.mean())
        fdes.append(err[-1])
    return float(np.mean(ades)), float(np.mean(fdes))


@pytest.fixture(scope="module")
def eth_smoke(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    raw = real_data("eth_ucy")
    out = tmp_path_factory.mktemp("smoke") / "eth-ucy"
    return out, _run("bash", "tools/reproduce.sh", "eth-ucy", raw, out, "--smoke")


def test_eth_ucy_smoke_runs_every_stage_and_reports(eth_smoke):
    out, res = eth_smoke
    assert res.stdout.strip().splitlines()[-1] == f"report: {out / 'report' / 'report.md'}"
    steps = [line.split("\t")[0] for line in (out / "timings.tsv").read_text().splitlines()]
    assert steps == ["preprocess", "label-tail", "train zara1", "predict amd zara1", "predict cv zara1",
                     "predict kalman zara1", "evaluate"]
    metrics = (out / "runs" / "zara1" / "metrics.csv").read_text().splitlines()
    assert len(metrics) == 2                                     # header + the one smoke epoch
    manifest = json.loads((out / "data" / "manifest.json").read_text())
    assert set(manifest["parts"]) == {"zara1/train", "zara1/val", "zara1/test"}   # only the sliced split
    report = json.loads((out / "report" / "report.json").read_text())
    n_test = manifest["parts"]["zara1/test"]["samples"]
    assert {(i["model"], i["part"], i["samples"], i["num_modes"]) for i in report["inputs"]} == {
        ("amd", "zara1/test", n_test, 20), ("cv", "zara1/test", n_test, 1), ("kalman", "zara1/test", n_test, 1)}
    assert {"table1", "table5"} <= {t["key"] for t in report["tables"]}


def test_eth_ucy_smoke_cv_matches_the_raw_files(eth_smoke):
    out, _ = eth_smoke
    rep = make_results.Report.load(out / "report" / "report.json")
    cv = rep.get("cv", "zara1/test", 4.8, "all")
    sample_ids = pq.read_table(out / "predictions" / "zara1" / "cv.parquet", columns=["sample_id"]).column(0)
    ade, fde = _cv_from_raw(out / "raw-slice" / "zara1" / "test", sample_ids.to_pylist())
    assert cv["n"] == len(sample_ids)
    assert cv["minADE"] == pytest.approx(ade, abs=1e-4) and cv["minFDE"] == pytest.approx(fde, abs=1e-4)


def test_tail_stats_of_the_smoke_tails(eth_smoke):
    out, _ = eth_smoke
    path = out / "data" / "zara1" / "test" / "tails.parquet"
    t = pq.read_table(path, columns=["kalman_fde", "rest"])
    fde, rest = t.column("kalman_fde").to_numpy(), t.column("rest").to_numpy(zero_copy_only=False)
    line = tail_stats.part_stats(path)
    assert line.startswith(f"samples {len(fde)}; mean Kalman FDE (m): all {np.nanmean(fde):.2f} ")
    assert f" rest {np.nanmean(fde[rest]):.2f} " in line


def test_ablations_smoke_reuses_the_full_run_and_builds_table6(eth_smoke, tmp_path):
    out, _ = eth_smoke
    rec = tmp_path / "recorded"
    res = _run("bash", "tools/ablations.sh", real_data("eth_ucy"), out, "--smoke", "--variants", "base full",
               "--record", str(rec))
    for name in ("schedule.json", "report/report.json"):          # what Table 6 is built from, kept small
        assert (rec / "zara1" / name).read_bytes() == (out / "ablations" / "zara1" / name).read_bytes()
    assert "full: reusing" in res.stderr                        # same schedule as reproduce.sh's zara1 run
    assert (out / "ablations" / "zara1" / "full").resolve() == (out / "runs" / "zara1").resolve()
    report = json.loads((out / "ablations" / "zara1" / "report" / "report.json").read_text())
    t6 = next(t for t in report["tables"] if t["key"] == "table6")
    assert [row[1] for row in t6["rows"]] == ["base", "full"]

    doc = make_results.main(["--eth-ucy", str(out), "--nuscenes", str(tmp_path / "absent"),
                             "--out", str(tmp_path / "results.md")]).read_text()
    rep = make_results.Report.load(out / "report" / "report.json")
    amd = rep.get("amd", "zara1/test", 4.8, "all")
    cv = rep.get("cv", "zara1/test", 4.8, "all")
    assert f"| ZARA1 | {amd['minADE']:.2f}/{amd['minFDE']:.2f} | 0.16/0.26 | {cv['minADE']:.2f}/{cv['minFDE']:.2f} |" in doc
    assert "| ETH | not yet run | 0.32/0.42 | not yet run | not yet run |" in doc      # unrun splits: no numbers
    assert "| minADE_5 | not yet run | 1.23 | not yet run | not yet run |" in doc
    abl = make_results.Report.load(out / "ablations" / "zara1" / "report" / "report.json")
    base = abl.get(abl.model_for_ablation("base"), "zara1/test", 4.8, "top_1pct")
    assert f"| A base | × × × × | {base['minADE']:.2f}/{base['minFDE']:.2f} | 1.55/2.41 |" in doc
    assert "| B noTA | × ✓ ✓ ✓ | not yet run | 1.47/2.05 |" in doc


def test_nuscenes_smoke_on_mini(tmp_path):
    raw = real_data("nuscenes_pred_agentformer", "mini")
    out = tmp_path / "nus"
    res = _run("bash", "tools/reproduce.sh", "nuscenes", raw, out, "--smoke")
    assert res.stdout.strip().splitlines()[-1] == f"report: {out / 'report' / 'report.md'}"
    manifest = json.loads((out / "data" / "manifest.json").read_text())
    rep = make_results.Report.load(out / "report" / "report.json")
    assert rep.samples("amd", "val") == manifest["parts"]["val"]["samples"]
    assert rep.k_of("amd") == 10
    assert sorted({k[2] for k in rep.records}) == [2.0, 4.0, 6.0]
    r = rep.get("amd", "val", 6.0, "all", 5)
    doc = make_results.main(["--eth-ucy", str(tmp_path / "absent"), "--nuscenes", str(out),
                             "--out", str(tmp_path / "results.md")]).read_text()
    assert f"| minADE_5 | {r['minADE']:.2f} | 1.23 |" in doc
    # the smoke model trains on mirrored scenes (the nuScenes default), so amd predict pooled the mirror image
    assert rep.ranking("amd") == "by coverage, over the scene and its mirror image"
    assert "Modes ranked by coverage, over the scene and its mirror image (docs/evaluate.md)." in doc


def test_scripts_are_executable():
    for name in ("reproduce.sh", "ablations.sh"):
        assert os.access(REPO / "tools" / name, os.X_OK), name


def test_reproduce_refuses_an_unknown_data_set(tmp_path):
    res = subprocess.run(["bash", "tools/reproduce.sh", "argoverse", str(tmp_path), str(tmp_path / "o")],
                         check=False, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "unknown data set 'argoverse'" in res.stderr


@pytest.mark.parametrize("args, message", [
    (["--bogus"], "unknown option: --bogus"),
    (["--seed", "1", "--smoke"], "no such file or folder"),        # options parsed, then the missing RAW refused
])
def test_scripts_refuse_an_unknown_option_and_a_missing_raw(tmp_path, args, message):
    for script, head in (("reproduce.sh", ["eth-ucy"]), ("ablations.sh", [])):
        res = subprocess.run(["bash", f"tools/{script}", *head, str(tmp_path / "absent"), str(tmp_path / "o"),
                              *args], check=False, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=60)
        assert res.returncode == 2 and message in res.stderr, (script, res.stderr)
        assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("script", ["reproduce.sh", "ablations.sh", "results_from_zoo.sh", "train_zoo.sh"])
def test_scripts_without_arguments_print_their_whole_header(script):
    """The usage text is the script's header comment, all of it and nothing after it (exit 2)."""
    lines = (REPO / "tools" / script).read_text().splitlines()
    header = [line[2:] if line.startswith("# ") else line[1:] for line in
              lines[1:next(i for i, line in enumerate(lines[1:], 1) if not line.startswith("#"))]]
    res = subprocess.run(["bash", f"tools/{script}"], check=False, cwd=REPO, env=_env(), capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and res.stderr.splitlines() == header, res.stderr


def test_predict_models_predicts_the_model_anew_and_the_baselines_once(tmp_path):
    """Re-running a script after the checkpoint changed replaces its predictions; the baselines are kept."""
    calls = tmp_path / "calls.txt"
    stub = write_stub(tmp_path / "amd", calls)
    script = f'source tools/lib.sh; OUT={tmp_path}; for i in 1 2; do predict_models part {tmp_path}/p ckpt; done'
    res = subprocess.run(["bash", "-c", script], check=False, cwd=REPO, env={**_env(), "AMD": str(stub)},
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    lines = calls.read_text().splitlines()
    assert lines.count(f"predict part --checkpoint ckpt --out {tmp_path}/p/amd.parquet --overwrite") == 2
    assert [line.split()[3] for line in lines if "--model" in line] == ["cv", "kalman"]
